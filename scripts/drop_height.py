"""Bulk porosity and the wall layer against the drop height (issue 13, dry beds).

Runs jobs/drop-height.yaml under mpiexec (resumable) unless its results file exists (a sweep
writes it once every packing is done), refuses a results file of any other config (its stored
config fingerprint), then writes docs/validation-drop-height.md and its figure from that file
alone: for the Fig. 2 bed under the inertial model released h above the local bed top (h/d = 0
to 5) and at the top of the container (the paper's), beside the quasi-static model, the bulk
porosity (window core), the first minimum and maximum of the wall profile, each +/- SE, and the
impacts and rest-rule firings per sphere. The figures are measured as docs/validation.md
measures Fig. 2 (scripts/reproduce_paper.figures_of). No number is typed here.

    python scripts/drop_height.py [--ranks 2] [--results drop-height.h5] [--no-run]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np

from packbed.bench import machine
from packbed.config import config_fingerprint, load_config

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reproduce_paper import PAPER, figures_of  # a sibling script

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "jobs" / "drop-height.yaml"
DOC = ROOT / "docs" / "validation-drop-height.md"
FIGURE = ROOT / "docs" / "validation" / "drop-height.png"
ROWS = ("bulk_core", "min1_value", "min1_position", "max1_value")
TITLES = {"bulk_core": "bulk (window core)", "min1_value": "first minimum",
          "min1_position": "its position [r]", "max1_value": "first maximum"}


def _paper(figure: str) -> tuple[float, str]:
    """The paper's Fig. 2 value of a figure, and its source (reproduce_paper.PAPER)."""
    for run, _, name, value, source in PAPER:
        if run == "fig2" and name == figure:
            return value, source
    raise KeyError(figure)


def read_cases(path: Path) -> tuple[list[dict], dict]:
    """Per case: label, motion, release rule and height / d, figures +/- SE, packings, failed
    packings, impacts and rest-rule firings per sphere; and the sweep's timing."""
    cases, sweep = figures_of(path)
    with h5py.File(path, "r") as f:
        for case, name in zip(cases, sorted(k for k in f if k.startswith("case_")), strict=True):
            g = f[name]
            motion = g["parameters/motion"][()].decode()
            case["motion"] = motion
            case["failed"] = int(g["failures/replica"].size) if "failures" in g else 0
            spheres = float(np.sum(g["n_spheres"][()]))
            if motion == "inertial":
                release = g["parameters/inertial/release"][()].decode()
                height = float(g["parameters/inertial/release_height"][()])
                case["release"] = release
                case["h_over_d"] = height / case["diameter"] if release == "above_bed" else None
                case["impacts"] = float(np.sum(g["n_impacts"][()])) / spheres
                case["rest_rule"] = float(np.sum(g["n_rest_rule"][()])) / spheres
            else:
                case["release"] = None
                case["h_over_d"] = None
    return cases, sweep


def stored_fingerprint(path: Path) -> str | None:
    """The config fingerprint a results file was written with (packbed.config)."""
    with h5py.File(path, "r") as f:
        return f.attrs.get("config_fingerprint")


def _value(case: dict, name: str) -> str:
    e = case["figures"][name]
    return f"{e['value']:.4f} +/- {e['se']:.4f}"


def _plot(cases: list[dict]) -> None:
    """Against h/d, +/- SE: the bulk porosity (top) and the wall layer's first minimum and
    maximum (bottom); the top release, the quasi-static values and the paper's beside."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    above = [c for c in cases if c["h_over_d"] is not None]
    quasi = next(c for c in cases if c["motion"] == "quasistatic")
    top = next(c for c in cases if c["release"] == "top")
    x = np.array([c["h_over_d"] for c in above])
    fig, axes = plt.subplots(2, 1, figsize=(5, 6), dpi=100, sharex=True)
    panels = ((axes[0], ("bulk_core",)), (axes[1], ("min1_value", "max1_value")))
    for ax, names in panels:
        for colour, name in zip(("C0", "C2"), names, strict=False):
            values = [c["figures"][name] for c in above]
            ax.errorbar(x, [v["value"] for v in values], yerr=[v["se"] for v in values],
                        fmt="o-", color=colour, label=f"{TITLES[name]}: inertial, released h "
                        "above the bed")
            q, t = quasi["figures"][name], top["figures"][name]
            ax.axhspan(q["value"] - q["se"], q["value"] + q["se"], color="0.85")
            ax.axhline(q["value"], color="0.4", lw=1)
            ax.axhline(t["value"], color=colour, ls="--", lw=1)
            ax.axhline(_paper(name)[0], color="k", ls=":", lw=1)
        ax.set_ylabel("porosity")
        ax.legend(fontsize=7, loc="center right")
    axes[0].set_title("grey: quasi-static (+/- SE); dashed: released at the top; dotted: the "
                      "paper", fontsize=8)
    axes[1].set_xlabel("drop height above the local bed top, h / d")
    fig.tight_layout()
    FIGURE.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIGURE)
    plt.close(fig)


def _change(first: dict, last: dict, name: str) -> tuple[float, float]:
    """A figure's change from one case to another, and its SE."""
    a, b = first["figures"][name], last["figures"][name]
    return b["value"] - a["value"], float(np.hypot(a["se"], b["se"]))


def _sentences(cases: list[dict]) -> str:
    """What the numbers say: the trends with h, and which case comes closest to the paper."""
    above = sorted((c for c in cases if c["h_over_d"] is not None), key=lambda c: c["h_over_d"])
    quasi = next(c for c in cases if c["motion"] == "quasistatic")
    first, last = above[0], above[-1]
    span = f"From h/d = {first['h_over_d']:g} to {last['h_over_d']:g}"
    parts = []
    for name in ("bulk_core", "min1_value", "max1_value"):
        change, se = _change(first, last, name)
        parts.append(f"the {TITLES[name]} changes by {change:+.4f} +/- {se:.4f} "
                     f"({change / se:+.1f} SE)")
    gap, gap_se = _change(quasi, first, "bulk_core")
    out = [f"{span} {', '.join(parts)}.",
           (f"Released at rest just above the bed (h = 0) the bulk is {gap:+.4f} +/- "
            f"{gap_se:.4f} from the quasi-static bed's ({gap / gap_se:+.1f} SE)")]
    if abs(gap) > 2.0 * gap_se:
        out[-1] += (": h = 0 is not the quasi-static limit (a sphere released at rest still "
                    "gains speed on the way down its supports, and its impacts are plastic).")
    else:
        out[-1] += ": within 2 SE of the quasi-static limit."
    top = next(c for c in cases if c["release"] == "top")
    drop, drop_se = _change(first, top, "bulk_core")
    out.append(f"Released at the top of the container (the paper's choice) the bulk is "
               f"{drop:+.4f} +/- {drop_se:.4f} from h = 0's ({drop / drop_se:+.1f} SE).")
    for name in ("bulk_core", "min1_value", "max1_value"):
        paper, source = _paper(name)
        closest = min(cases, key=lambda c: abs(c["figures"][name]["value"] - paper))
        e = closest["figures"][name]
        out.append(f"Closest to the paper's {TITLES[name]} {paper:g} ({source}): "
                   f"{closest['label']} ({closest['motion']}), {_value(closest, name)}, "
                   f"{(e['value'] - paper) / e['se']:+.1f} SE from it.")
    return " ".join(out)


def render(cases: list[dict], sweep: dict, results: Path) -> str:
    """docs/validation-drop-height.md from the cases read from the results file."""
    lines = [
        "# Bulk porosity against the drop height",
        "",
        (f"Generated by `python scripts/drop_height.py` from `{results.name}` "
         "(`jobs/drop-height.yaml`: the Fig. 2 bed, r = 0.05 in the unit cube, K = 0, dry, no "
         "drag). Figures measured as in docs/validation.md (folded plane profiles, the steady "
         "window 3 d clear of the side walls; SEs over the packings, the profile figures' by "
         "the delete-group jackknife). The sweep took "
         f"{sweep['wall_seconds']:.0f} s on {sweep['ranks']} ranks, {sweep['compute_seconds']:.0f} "
         f"s of compute ({machine()['cpu']}). Failed packings (on_failure: record) are left out. "
         "Do not edit by hand."),
        "",
        ("| case | release | h / d | packings | failed | "
         + " | ".join(TITLES[n] for n in ROWS) + " | impacts per sphere | rest rule per sphere |"),
        "| --- | --- | --- | --- | --- | " + " | ".join("---" for _ in ROWS) + " | --- | --- |",
    ]
    for c in cases:
        release = {"above_bed": "above the bed", "top": "at the top", None: "-"}[c["release"]]
        h = "-" if c["h_over_d"] is None else f"{c['h_over_d']:g}"
        counts = ((f"{c['impacts']:.2f} | {c['rest_rule']:.4f}") if c["motion"] == "inertial"
                  else "- | -")
        lines.append(f"| {c['label']} ({c['motion']}) | {release} | {h} | {c['replicas']} | "
                     f"{c['failed']} | " + " | ".join(_value(c, n) if n != "min1_position" else
                                                      f"{c['figures'][n]['value']:.3f} +/- "
                                                      f"{c['figures'][n]['se']:.3f}"
                                                      for n in ROWS) + f" | {counts} |")
    lines += [
        "",
        _sentences(cases),
        "",
        "![bulk porosity against the drop height](validation/drop-height.png)",
        "",
        ("Not here: the liquid case (bulk porosity against the drag time tau): the inertial "
         "settle step has no drag yet (docs/inertial.md, \"Not done yet\")."),
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ranks", type=int, default=2)
    parser.add_argument("--results", type=Path, default=ROOT / "drop-height.h5")
    parser.add_argument("--no-run", action="store_true", help="only write the report")
    args = parser.parse_args(argv)
    # A sweep writes its results file only once every packing is done (OUT.h5.partial/ before).
    if not args.results.exists():
        if args.no_run:
            parser.error(f"{args.results} does not exist (run without --no-run)")
        subprocess.run(["mpiexec", "-n", str(args.ranks), sys.executable, "-m", "packbed.sweep",
                        str(CONFIG), "-o", str(args.results), "--resume"], check=True)
    stored = stored_fingerprint(args.results)
    if stored != config_fingerprint(load_config(CONFIG)):
        parser.error(f"{args.results} is not a results file of {CONFIG.relative_to(ROOT)} (its "
                     f"config fingerprint {stored} is another sweep's): this report describes "
                     "that job only")
    cases, sweep = read_cases(args.results)
    _plot(cases)
    DOC.write_text(render(cases, sweep, args.results))
    print(f"wrote {DOC.relative_to(ROOT)} and {FIGURE.relative_to(ROOT)} from {args.results}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
