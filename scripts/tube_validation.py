"""Tubes against the literature (issue 14): mean porosity against D/d and radial profiles.

Runs jobs/tube-dd.yaml under mpiexec (resumable) unless its results file exists, then writes
docs/validation-tubes.md and its figures from that file alone: packbed's window porosity
+/- SE for each D/d beside Benyahia & O'Neill's correlation (as the `fluids` package implements
it), and the radial profile's wall value, first minimum and first maximum beside Mueller's
correlation (anchors.md; stated for D/d >= 13, shown for every D/d). No number is typed here.

    python scripts/tube_validation.py [--ranks 2] [--results tube-dd.h5] [--no-run]
"""

from __future__ import annotations

import argparse
import itertools
import math
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np

from packbed.bench import machine

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "jobs" / "tube-dd.yaml"
DOC = ROOT / "docs" / "validation-tubes.md"
FIGURES = ROOT / "docs" / "validation"
# Mueller (1992), anchors.md: eps(s) = eps_b + (1 - eps_b) J0(a s) exp(-b s), s in diameters.
MUELLER_MIN_DD = 13.0


def benyahia_oneill(dd: float) -> float:
    """Benyahia & O'Neill's mean voidage of spheres in a tube of D/d = dd (fluids package)."""
    try:
        from fluids import voidage_Benyahia_Oneil
    except ImportError as err:  # an optional dependency of this script only
        raise SystemExit("this script needs the fluids package: pip install fluids") from err
    return float(voidage_Benyahia_Oneil(Dpe=1.0, Dt=dd, sphericity=1.0))


def _bessel_j0(x: np.ndarray) -> np.ndarray:
    """J0 by its integral (1/pi) int_0^pi cos(x sin t) dt, to about 1e-12 with 400 points."""
    t = (np.arange(400) + 0.5) * math.pi / 400
    return np.cos(np.multiply.outer(np.asarray(x, dtype=float), np.sin(t))).mean(axis=-1)


def mueller(s: np.ndarray, dd: float) -> np.ndarray:
    """Mueller's radial porosity at s diameters from the wall of a tube of D/d = dd."""
    a = 7.45 - 11.25 / dd
    b = 0.315 - 0.725 / dd
    eps_b = 0.365 + 0.220 / dd
    return eps_b + (1.0 - eps_b) * _bessel_j0(a * s) * np.exp(-b * s)


def _extrema(s: np.ndarray, eps: np.ndarray) -> dict[str, float]:
    """First minimum and the maximum after it (position, value) of a profile from the wall."""
    inner = np.flatnonzero((eps[1:-1] < eps[:-2]) & (eps[1:-1] <= eps[2:])) + 1
    out = {"min1_position": math.nan, "min1_value": math.nan,
           "max1_position": math.nan, "max1_value": math.nan}
    if inner.size:
        i = int(inner[0])
        out["min1_position"], out["min1_value"] = float(s[i]), float(eps[i])
        after = np.flatnonzero((eps[i + 1:-1] > eps[i:-2]) & (eps[i + 1:-1] >= eps[i + 2:]))
        if after.size:
            j = int(after[0]) + i + 1
            out["max1_position"], out["max1_value"] = float(s[j]), float(eps[j])
    return out


def read_cases(path: Path) -> list[dict]:
    """Per case: D/d, packings, window porosity +/- SE, the radial profile +/- SE."""
    cases = []
    with h5py.File(path, "r") as f:
        for name in sorted(k for k in f if k.startswith("case_")):
            g = f[name]
            # The case's stored parameters (units L) and the largest sphere diameter d.
            dd = float(g["parameters/box/tube/diameter"][()]) / float(g.attrs["diameter"])
            cases.append({
                "label": str(g.attrs["label"]),
                "dd": dd,
                "n": int(g["window_porosity_n"][()]),
                "window": float(g["window_porosity_mean"][()]),
                "window_se": float(g["window_porosity_se"][()]),
                "s": g["wall_distance"][()],
                "profile": g["porosity_radial_mean"][()],
                "profile_se": g["porosity_radial_se"][()],
                "window_z": [float(v) for v in g.attrs["window_z"]],
                "failed": int(g["failures/replica"].size) if "failures" in g else 0,
                "seconds": float(np.sum(g["timing/build_seconds"][()])
                                 + np.sum(g["timing/analysis_seconds"][()])),
            })
    return sorted(cases, key=lambda c: c["dd"])


def _plots(cases: list[dict]) -> list[str]:
    """The two figures (PNG): mean porosity against D/d; radial profiles against Mueller's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    FIGURES.mkdir(parents=True, exist_ok=True)
    dd = np.array([c["dd"] for c in cases])
    fig, ax = plt.subplots(figsize=(5, 3.4), dpi=100)
    ax.errorbar(dd, [c["window"] for c in cases], yerr=[c["window_se"] for c in cases],
                fmt="o", label="packbed (K = 0, quasi-static), +/- SE")
    grid = np.geomspace(dd.min(), dd.max(), 100)
    ax.plot(grid, [benyahia_oneill(x) for x in grid], label="Benyahia & O'Neill (2005)")
    ax.set_xscale("log")
    ax.set_xlabel("D/d")
    ax.set_ylabel("mean porosity")
    ax.legend(fontsize=8)
    fig.tight_layout()
    names = ["tubes-mean-porosity.png"]
    fig.savefig(FIGURES / names[0])
    plt.close(fig)
    wide = [c for c in cases if c["dd"] >= 5]
    fig, axes = plt.subplots(len(wide), 1, figsize=(5, 1.9 * len(wide)), dpi=100, sharex=True)
    for ax, c in zip(np.atleast_1d(axes), wide, strict=True):
        keep = c["s"] <= 5.0
        ax.plot(c["s"][keep], c["profile"][keep], label=f"packbed, {c['label']}")
        ax.plot(c["s"][keep], mueller(c["s"][keep], c["dd"]), "--", label="Mueller (1992)")
        ax.set_ylabel("porosity")
        ax.legend(fontsize=7)
    np.atleast_1d(axes)[-1].set_xlabel("distance from the wall / d")
    fig.tight_layout()
    names.append("tubes-radial-profiles.png")
    fig.savefig(FIGURES / names[1])
    plt.close(fig)
    return names


def _sentence_mean(cases: list[dict]) -> str:
    """The sentence on the mean porosity against Benyahia & O'Neill, from the numbers."""
    diffs = [c["window"] - benyahia_oneill(c["dd"]) for c in cases]
    falls = all(a["window"] > b["window"] for a, b in itertools.pairwise(cases))
    return (
        f"packbed's mean porosity {'falls' if falls else 'does not fall monotonically'} with "
        f"D/d, from {cases[0]['window']:.3f} at D/d = {cases[0]['dd']:g} to "
        f"{cases[-1]['window']:.3f} at D/d = {cases[-1]['dd']:g}; it differs from the "
        f"correlation by {min(diffs):+.3f} to {max(diffs):+.3f}. The correlation fits measured "
        "(poured, vibrated) beds, whose bulk is about 0.36 by its own D/d -> infinity limit "
        f"({benyahia_oneill(1e9):.3f}); sequential deposition without adhesion is looser "
        "(docs/validation.md: about 0.42 in the bulk of a box), and the difference at the "
        "largest D/d measures that, not the wall."
    )


def _sentence_profiles(rows: list[tuple[dict, dict, dict]]) -> str:
    """The sentence on the first minimum against Mueller's, from the numbers."""
    wide = [(c, ours, theirs) for c, ours, theirs in rows if c["dd"] >= MUELLER_MIN_DD]
    if not wide:
        return ""
    parts = [
        f"D/d = {c['dd']:g}: first minimum {ours['min1_value']:.3f} at "
        f"{ours['min1_position']:.2f} d against Mueller's {theirs['min1_value']:.3f} at "
        f"{theirs['min1_position']:.2f} d"
        for c, ours, theirs in wide
    ]
    return ("Where Mueller's correlation is stated to hold (D/d >= "
            f"{MUELLER_MIN_DD:g}): " + "; ".join(parts) + ". Mueller fitted a smooth "
            "damped Bessel function to measured, averaged profiles; packbed's are exact "
            "porosities of the coaxial cylinder, averaged over the packings.")


def render(cases: list[dict], results: Path, seconds: float | None, ranks: int) -> str:
    """docs/validation-tubes.md from the cases read from the results file."""
    compute = sum(c["seconds"] for c in cases)
    timing = (f"Its packings took {compute:.0f} s of compute (build, check() and analysis, "
              f"summed over the ranks; {machine()['cpu']})"
              + (f", {seconds:.0f} s on {ranks} ranks. " if seconds else ". "))
    lines = [
        "# Tubes: packbed against the literature",
        "",
        (f"Generated by `python scripts/tube_validation.py` from `{results.name}` "
         "(`jobs/tube-dd.yaml`: monodisperse, K = 0, quasi-static, each tube 24 d high, "
         "measured over its whole cross-section in the window given in the table). "
         f"{timing}Failed packings (on_failure: record) are left out of the means. "
         "Do not edit by hand."),
        "",
        "## Mean porosity against D/d",
        "",
        ("| D/d | packings | failed | window z / d | packbed +/- SE | Benyahia & O'Neill | "
         "difference |"),
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in cases:
        bo = benyahia_oneill(c["dd"])
        lines.append(
            f"| {c['dd']:g} | {c['n']} | {c['failed']} | "
            f"{c['window_z'][0]:g}-{c['window_z'][1]:g} | "
            f"{c['window']:.4f} +/- {c['window_se']:.2g} | {bo:.4f} | {c['window'] - bo:+.4f} |"
        )
    rows = []
    for c in cases:
        fine = np.linspace(0.0, min(5.0, c["s"][-1]), 5001)
        rows.append((c, _extrema(c["s"], c["profile"]), _extrema(fine, mueller(fine, c["dd"]))))
    lines += [
        "",
        _sentence_mean(cases),
        "",
        "## Radial profiles near the wall",
        "",
        ("Wall value, first minimum and the maximum after it of the radial profile (the "
         "porosity of the coaxial cylinder at that distance from the wall), packbed's mean "
         "over the packings, beside Mueller's correlation (stated for D/d >= "
         f"{MUELLER_MIN_DD:g}; shown for every D/d). Distances in diameters from the wall."),
        "",
        ("| D/d | wall | first min at | first min | max at | max | Mueller: min at | min | "
         "max at | max |"),
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c, ours, theirs in rows:
        lines.append(
            f"| {c['dd']:g} | {c['profile'][0]:.4f} | {ours['min1_position']:.2f} | "
            f"{ours['min1_value']:.3f} | {ours['max1_position']:.2f} | {ours['max1_value']:.3f} | "
            f"{theirs['min1_position']:.2f} | {theirs['min1_value']:.3f} | "
            f"{theirs['max1_position']:.2f} | {theirs['max1_value']:.3f} |"
        )
    lines += [
        "",
        _sentence_profiles(rows),
        "",
        "![mean porosity against D/d](validation/tubes-mean-porosity.png)",
        "",
        "![radial profiles](validation/tubes-radial-profiles.png)",
        "",
        ("Not yet: de Klerk's correlation (anchors.md gives it as recalled, to be checked "
         "against the paper before use), the wall-layer thickness n_w against D/d, binary and "
         "four-fraction tubes, the inertial model in a tube (not implemented), D/d = 2 exactly "
         "(the engine stalls: wip/tube-dd2-reentry.patch), and this section inside "
         "docs/validation.md (scripts/reproduce_paper.py does not run the tubes yet)."),
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ranks", type=int, default=2)
    parser.add_argument("--results", type=Path, default=ROOT / "tube-dd.h5")
    parser.add_argument("--no-run", action="store_true", help="only write the report")
    args = parser.parse_args(argv)
    seconds = None
    if not args.results.exists():
        if args.no_run:
            parser.error(f"{args.results} does not exist (run without --no-run)")
        start = time.perf_counter()
        subprocess.run(["mpiexec", "-n", str(args.ranks), sys.executable, "-m", "packbed.sweep",
                        str(CONFIG), "-o", str(args.results), "--resume"], check=True)
        seconds = time.perf_counter() - start
    cases = read_cases(args.results)
    _plots(cases)
    DOC.write_text(render(cases, args.results, seconds, args.ranks))
    print(f"wrote {DOC.relative_to(ROOT)} and its figures from {args.results}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
