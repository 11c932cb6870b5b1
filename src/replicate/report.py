"""``python -m replicate.report``: regenerate the report's tables from ``data/results`` and the schemas.

The report, ``paper/README.md``, is prose around generated blocks delimited by
``<!-- BEGIN name -->`` and ``<!-- END name -->``; this command rewrites every block:

* ``claims``: every claim of :mod:`replicate.claims`, our measurement with its CI, the
  status measured and the status recorded;
* ``parameters``: every model parameter and hyper-parameter with its value, unit and source
  or the assumption behind it, from the field metadata of the schemas (:mod:`replicate.schema`);
* ``table5``: Table 5 as measured, from ``data/results/table5/table5.md``.

So the report's numbers cannot drift from the results: rerun the experiments, then this.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from replicate.claims import evaluate, load_results



def claims_block(results: dict) -> str:
    rows = ["| claim | the paper says | we measure (95 % CI) | status | recorded |", "|---|---|---|---|---|"]
    for claim, measured in evaluate(results):
        if measured is None:
            rows.append(f"| `{claim.id}` | {claim.statement} | not run | | {claim.expected} |")
            continue
        flag = "" if measured.status == claim.expected else " **(differs)**"
        rows.append(f"| `{claim.id}` | {claim.statement} | {measured.evidence} | **{measured.status}**{flag} | "
                    f"{claim.expected}: {claim.why} |")
    return "\n".join(rows)


def parameters_block() -> str:
    """Every model parameter and hyper-parameter with its default, unit and source, from the
    schemas' field metadata (:func:`replicate.schema.parameter_table`)."""
    from replicate.schema import parameter_table

    return parameter_table()


def table5_block(results_root: Path) -> str:
    path = Path(results_root) / "table5" / "table5.md"
    return path.read_text().strip() if path.exists() else "(run `python -m replicate +exp=table5`)"


def fill(text: str, blocks: dict[str, str]) -> str:
    """Replace the content of each ``<!-- BEGIN name -->`` ... ``<!-- END name -->`` block."""
    for name, content in blocks.items():
        pattern = re.compile(rf"(<!-- BEGIN {name} -->\n).*?(<!-- END {name} -->)", re.S)
        if not pattern.search(text):
            raise ValueError(f"the report has no block {name!r}")
        text = pattern.sub(lambda m: m.group(1) + content + "\n" + m.group(2), text)
    return text


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    report = Path(argv[0] if argv else "paper/README.md")
    results_root = Path(argv[1] if len(argv) > 1 else "data/results")
    if not report.exists() or not results_root.is_dir():
        print(f"error: needs the report {report} and the results folder {results_root} "
              "(run from the repository root, after python -m replicate.all)", file=sys.stderr)
        return 2
    results = load_results(results_root)
    text = fill(report.read_text(), {"claims": claims_block(results), "parameters": parameters_block(),
                                      "table5": table5_block(results_root)})
    report.write_text(text)
    print(f"report: {report} regenerated from {results_root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
