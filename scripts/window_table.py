"""The measuring-window table of docs/profiles.md, from sweep results files.

    python scripts/window_table.py RESULTS.h5 [RESULTS.h5 ...]

One Markdown row per case: its label, the window's z range and the rule that chose it, the bulk
porosity (mean +/- standard error over the packings), the first minimum of the folded wall
profile within one diameter of the wall (mean +/- SE at that point, and where, in diameters), the
drift of the porosity across the window and the warnings. Every number comes from the files;
files of packbed 0.2 (one window per packing, 3 diameters below its highest sphere) are read too.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from packbed.io import read_results

HEADER = ("| case | window z | rule | bulk porosity | first minimum | drift across the window |"
          " warnings |\n| --- | --- | --- | --- | --- | --- | --- |")


def rows(path: Path) -> list[str]:
    """The table rows of every case in one results file."""
    data = read_results(path)
    out = []
    for index in range(int(data["/@attrs"]["n_cases"])):
        g = f"/case_{index:03d}"
        attrs = data[f"{g}@attrs"]
        d = float(attrs["diameter"])
        distance = data[f"{g}/distance"]
        mean, se = data[f"{g}/porosity_folded_mean"], data[f"{g}/porosity_folded_se"]
        near = np.flatnonzero((distance > 0.25 * d) & (distance < d))
        at = near[np.argmin(mean[near])]
        window = data[f"{g}/window"][:, 2]
        warnings = [name for name in ("loose_top_warning", "drift_warning",
                                                   "segregation_warning") if attrs.get(name)]
        if "window_rule" in attrs:
            rule, z = attrs["window_rule"], f"[{window[0, 0]:.4g}, {window[0, 1]:.4g}]"
            drift = (f"{float(data[f'{g}/porosity_drift_mean']):+.4f} +/- "
                     f"{float(data[f'{g}/porosity_drift_se']):.4f}")
        else:  # files of packbed <= 0.2: a window per packing, 3 d below its highest sphere
            rule = "3 d below each bed top (packbed 0.2)"
            z = f"[{window[:, 0].mean():.4g}, {window[:, 1].mean():.4g}] (mean)"
            drift = "not measured"
        out.append(
            f"| {attrs['label']} ({path.name}) | {z} | {rule} "
            f"| {float(data[f'{g}/bulk_porosity_mean']):.4f} +/- "
            f"{float(data[f'{g}/bulk_porosity_se']):.4f} "
            f"| {mean[at]:.4f} +/- {se[at]:.4f} at {distance[at] / d:.3f} d "
            f"| {drift} | {', '.join(warnings) or 'none'} |")
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="+", type=Path, help="sweep results files")
    args = parser.parse_args(argv)
    print(HEADER)
    for path in args.results:
        for row in rows(path):
            print(row)


if __name__ == "__main__":
    main()
