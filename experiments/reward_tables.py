"""Table 2 and Figure 2's numbers of a ``lerp analyze`` folder, remade from its ``report.json`` (the per-run
metrics it kept): the report's groups (mean +- sample std over seeds) and ``report.md``, as ``lerp analyze``
writes them now, without the run folders (no reward is recomputed; the figures are not redrawn).

    python -m experiments.reward_tables ANALYSIS_FOLDER [--out OTHER_FOLDER]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lerp.analysis.analyze import group_runs, markdown
from lerp.io import read_json, write_json


def remake(folder: Path, out: Path) -> None:
    report = read_json(folder / "report.json")
    groups, grouped = group_runs(report["runs"])
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "report.json", {"runs": report["runs"], "groups": grouped})
    md = markdown(groups).rstrip("\n").split("\n")
    if md[-1].startswith("Figures:"):  # name the figures this folder keeps
        pngs = sorted(p.name for p in folder.glob("*.png"))
        md[-1] = ("Figures: " + ", ".join(f"`{p}`" for p in pngs) + "." if pngs else "No figures are kept here.")
    (out / "report.md").write_text("\n".join(md) + "\n")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.reward_tables", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder", type=Path, help="a `lerp analyze` output folder (its report.json)")
    ap.add_argument("--out", type=Path, default=None, help="where to write (default: the folder itself)")
    args = ap.parse_args(argv)
    remake(args.folder, args.out or args.folder)


if __name__ == "__main__":
    main()
