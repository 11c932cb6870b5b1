"""The largest change of any number in ``data/results/*/*.csv`` between two checkouts.

    python benchmarks/compare_results.py OLD_TREE NEW_TREE

After a regeneration: one line per table whose numbers moved (the largest absolute change, its
column and row, the two values), so a closing note can list what moved and by how much.
"""

import sys
from pathlib import Path

import pandas as pd


def main(old: Path, new: Path) -> None:
    for f in sorted(old.glob("data/results/*/*.csv")):
        name, g = f.relative_to(old), new / f.relative_to(old)
        if not g.exists():
            print(f"{name}\tmissing in {new}")
            continue
        a, b = pd.read_csv(f), pd.read_csv(g)
        if a.shape != b.shape or list(a.columns) != list(b.columns):
            print(f"{name}\tshape {a.shape} -> {b.shape}")
            continue
        d = (a.select_dtypes("number") - b.select_dtypes("number")).abs()
        if d.size and d.max().max() > 0:
            col = d.max().idxmax()
            row = d[col].idxmax()
            print(f"{name}\tmax abs {d[col][row]:.4g}\t{col}[{row}] {a[col][row]} -> {b[col][row]}")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
