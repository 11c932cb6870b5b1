"""``python -m replicate.readme``: regenerate the generated blocks of the README from the code.

The README, like the report, is prose around blocks delimited by ``<!-- BEGIN name -->`` and
``<!-- END name -->``; this command rewrites:

* ``step_quantities``: what a reward can ask for on each node, with units, from the nodes'
  declarations (:data:`replicate.models.body_node.STEP_QUANTITIES`,
  :data:`replicate.models.buoy.STEP_QUANTITIES`).

``tests/test_step_quantities.py`` asserts that the committed README equals the generated text.
"""

from __future__ import annotations

import sys
from pathlib import Path

from replicate.models import body_node, buoy
from replicate.report import fill

RECORDS = (body_node.STEP_QUANTITIES, buoy.STEP_QUANTITIES)


def step_quantities_block() -> str:
    """A Markdown list of each node's step quantities: name, unit, meaning."""
    return "\n\n".join(f"On the {record.node}:\n\n{record.markdown()}" for record in RECORDS)


def generate(text: str) -> str:
    """``text`` (the README) with every generated block rewritten."""
    return fill(text, {"step_quantities": step_quantities_block()})


def main(argv=None) -> int:
    path = Path(next(iter(sys.argv[1:] if argv is None else argv), "README.md"))
    if not path.exists():
        print(f"error: no {path} (run from the repository root)", file=sys.stderr)
        return 2
    path.write_text(generate(path.read_text()))
    print(f"readme: {path} regenerated")
    return 0


if __name__ == "__main__":
    sys.exit(main())
