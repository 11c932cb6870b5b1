"""python -m replicate.precompile: a wrong part is one line; a part's stamp says it was compiled
for the kernels as they are, and no longer once compiled.py changes."""

from __future__ import annotations

import shutil

from replicate import precompile


def test_a_part_that_does_not_exist_gives_one_line_and_exit_code_2(capsys):
    assert precompile.main(["body", "boat"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "'boat'" in err[0] and "body, buoy" in err[0]


def test_a_stamp_holds_for_the_kernels_as_they_were_compiled(tmp_path, monkeypatch):
    source = tmp_path / "replicate" / "compiled.py"
    source.parent.mkdir()
    shutil.copy(precompile._source(), source)
    monkeypatch.setattr(precompile, "_source", lambda: source)
    assert not precompile.done()
    for part in precompile.PARTS:
        path = precompile.stamp(part)
        assert path.parent == source.parent / "__pycache__"
        path.parent.mkdir(exist_ok=True)
        path.touch()
    assert precompile.done()
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "elsewhere"))  # another cache
    assert not precompile.done()
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    assert precompile.done()
    source.write_text(source.read_text() + "\n# edited\n")  # numba compiles again: so do we
    assert not precompile.done()
