"""Tubes against the literature (issue 14): mean porosity against D/d, radial profiles, the wall
layer, a box against a tube, check() on mixtures in tubes.

Runs jobs/tube-dd.yaml and jobs/box-vs-tube.yaml under mpiexec (resumable, one after the other)
unless their results files exist, then writes docs/validation-tubes.md and its figures from
those files alone: packbed's window porosity +/- SE for each D/d beside Benyahia & O'Neill's
correlation (as the `fluids` package implements it); the radial profile's wall value, first
minimum and first maximum beside Mueller's correlation (anchors.md; stated for D/d >= 13, shown
for every D/d); the wall layer against D/d (the first minimum with jackknife SEs, n_w); the bulk
porosity of a square box against a tube of the same cross-section; and the check() results of
scripts/tube_mixture_checks.py (its JSON, docs/validation/tube-mixture-checks.json). It also
writes the "Tubes" section of docs/validation.md: into docs/validation.json's "tubes" entry,
rendering validation.md again with scripts/reproduce_paper.py's render (which keeps the entry
when it regenerates the report). No number is typed here.

    python scripts/tube_validation.py [--ranks 2] [--results tube-dd.h5]
                                      [--box-tube-results box-vs-tube.h5] [--no-run]
"""

from __future__ import annotations

import argparse
import importlib.util
import itertools
import json
import math
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np

from packbed.bench import machine
from packbed.features import feature_estimates
from packbed.profiles import DEFAULT_MARGIN_DIAMETERS
from packbed.reference import mueller_porosity
from packbed.stats import summarize

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "jobs" / "tube-dd.yaml"
BOX_TUBE_CONFIG = ROOT / "jobs" / "box-vs-tube.yaml"
DOC = ROOT / "docs" / "validation-tubes.md"
FIGURES = ROOT / "docs" / "validation"
MIXTURE_CHECKS = FIGURES / "tube-mixture-checks.json"
VALIDATION_JSON = ROOT / "docs" / "validation.json"
VALIDATION_MD = ROOT / "docs" / "validation.md"
# n_w d^2 of a dense (hexagonal) monolayer of spheres on a flat wall: 2 / sqrt(3).
DENSE_LAYER = 2.0 / math.sqrt(3.0)
# Mueller (1992), anchors.md: eps(s) = eps_b + (1 - eps_b) J0(a s) exp(-b s), s in diameters.
MUELLER_MIN_DD = 13.0


def benyahia_oneill(dd: float) -> float:
    """Benyahia & O'Neill's mean voidage of spheres in a tube of D/d = dd (fluids package)."""
    try:
        from fluids import voidage_Benyahia_Oneil
    except ImportError as err:  # an optional dependency of this script only
        raise SystemExit("this script needs the fluids package: pip install fluids") from err
    return float(voidage_Benyahia_Oneil(Dpe=1.0, Dt=dd, sphericity=1.0))


def _cell(value: float, digits: int) -> str:
    """A table cell: the value to the digits, or - for nan (no such point)."""
    return "-" if math.isnan(value) else f"{value:.{digits}f}"


def mueller(s: np.ndarray, dd: float) -> np.ndarray:
    """Mueller's radial porosity at s diameters from the wall of a tube of D/d = dd
    (packbed.reference), nan where the correlation has no positive damping (D/d <= 2.3)."""
    s = np.asarray(s, dtype=float)
    try:
        return np.asarray(mueller_porosity(s, aspect=dd), dtype=float)
    except ValueError:
        return np.full_like(s, np.nan)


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


def _summary(group, name: str) -> tuple[float, float, int]:
    """(mean, SE, count) of a summarised scalar of a case; nan where the file has none (a
    results file written before the quantity existed)."""
    if f"{name}_mean" not in group:
        return math.nan, math.nan, 0
    return (float(group[f"{name}_mean"][()]), float(group[f"{name}_se"][()]),
            int(group[f"{name}_n"][()]))


def read_cases(path: Path) -> list[dict]:
    """Per case: D/d, packings, window porosity +/- SE, the radial profile +/- SE."""
    cases = []
    with h5py.File(path, "r") as f:
        for name in sorted(k for k in f if k.startswith("case_")):
            g = f[name]
            # The case's stored parameters (units L) and the largest sphere diameter d.
            d = float(g.attrs["diameter"])
            dd = float(g["parameters/box/tube/diameter"][()]) / d
            cases.append({
                "label": str(g.attrs["label"]),
                "dd": dd,
                "d": d,
                "profiles": g["porosity_radial"][()],
                "wall_density": _summary(g, "tube_wall_contact_density"),
                "core": _summary(g, "core_porosity"),
                "loose_top": bool(g.attrs["loose_top_warning"]),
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


def touching_cap_area(x: float, r: float, tube_radius: float) -> float:
    """Area of the coaxial cylinder rho = R - x (0 < x < 2 r) inside a sphere of radius r that
    touches the wall of a tube of radius R (its centre at a = R - r from the axis).

    At angle t from the centre's direction the cylinder's vertical chord through the sphere has
    half-length sqrt(c - 4 rho a sin^2(t/2)), c = x (2 r - x), so the area is the integral over t
    of 2 rho times that. With sin(t/2) = k sin u, k^2 = c / (4 rho a), it is
    8 rho k sqrt(c) int_0^{pi/2} cos^2 u / sqrt(1 - k^2 sin^2 u) du, smooth for k < 1 (Gauss-
    Legendre); k >= 1 (the chord spans the whole circle) is integrated over t directly. On a flat
    wall (R -> infinity) it is pi x (2 r - x)."""
    rho, a = tube_radius - x, tube_radius - r
    c = x * (2.0 * r - x)
    nodes, weights = np.polynomial.legendre.leggauss(96)
    k = math.sqrt(c / (4.0 * rho * a))
    if k < 1.0:
        u = 0.25 * math.pi * (nodes + 1.0)
        inner = np.cos(u) ** 2 / np.sqrt(1.0 - (k * np.sin(u)) ** 2)
        return float(8.0 * rho * k * math.sqrt(c) * 0.25 * math.pi * np.dot(weights, inner))
    t = 0.5 * math.pi * (nodes + 1.0)
    half = np.sqrt(np.maximum(c - 4.0 * rho * a * np.sin(0.5 * t) ** 2, 0.0))
    return float(2.0 * 2.0 * rho * 0.5 * math.pi * np.dot(weights, half))


def wall_layer(case: dict) -> dict:
    """The wall layer of a case from its results alone: the first minimum of the mean radial
    profile (value, position, and its depth below the bulk, the profile's mean from 3 d on) with
    jackknife SEs (packbed.features, 40 groups; positions also with the 0.02 d sampling's
    resolution), n_w d^2 (spheres touching the wall per wall area, times d^2) +/- SE, its share
    of a dense monolayer, and n_w d^2 again from the profile's first point off the wall (the
    solid there, 1 - eps(x), over what one touching sphere covers of that cylinder: only
    touching spheres reach that close, else it is larger)."""
    d = case["d"]
    found = feature_estimates(case["s"] * d, case["profiles"], diameter=d)
    density, density_se, _ = case["wall_density"]
    radius = 0.5 * case["dd"] * d
    x = float(case["s"][1]) * d
    per_sphere = touching_cap_area(x, 0.5 * d, radius)
    from_profile = (1.0 - float(case["profile"][1])) * (radius - x) / (radius * per_sphere) * d * d
    return {"min1_value": found["min1_value"], "min1_position": found["min1_position"],
            "min1_depth": found["min1_depth"], "nw": density * d * d,
            "nw_se": density_se * d * d, "dense_share": density * d * d / DENSE_LAYER,
            "nw_profile": from_profile, "profile_x": float(case["s"][1])}


def _trapezoid(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The trapezoid rule along the last axis (numpy's own is named differently across
    versions)."""
    return np.sum(0.5 * (y[..., 1:] + y[..., :-1]) * np.diff(x), axis=-1)


def core_from_profiles(kind: str, positions: np.ndarray, profiles: np.ndarray, size: float,
                       clear: float) -> np.ndarray:
    """Per packing, the porosity of the core ``clear`` d from the side walls, from its profile
    alone (lengths in d): a box's x profile (planes over the window's y range) averaged over
    x in [clear, size - clear]; a tube's radial profile (coaxial cylinders at ``positions``
    from the wall, tube diameter ``size``) weighted by the radius rho over rho <= size/2 - clear.
    Both are the trapezoid rule on exact section porosities."""
    eps = 1e-9
    if kind == "box":
        keep = (positions >= clear - eps) & (positions <= size - clear + eps)
        x = positions[keep]
        return _trapezoid(profiles[:, keep], x) / (x[-1] - x[0])
    keep = positions >= clear - eps
    rho = 0.5 * size - positions[keep]
    order = np.argsort(rho)
    rho, values = rho[order], profiles[:, keep][:, order]
    return _trapezoid(values * rho, rho) / _trapezoid(rho, rho)


def read_box_tube(path: Path, clear: float = 4.0) -> dict:
    """The box and the tube of jobs/box-vs-tube.yaml: for each, its label, size, window, the
    porosity of the core ``clear`` d from the side walls (core_from_profiles) +/- SE, the
    registry's 3 d core (the box's bulk_porosity, the tube's core_porosity) +/- SE, the
    profile's mean from the margin to ``clear`` less the core's (how far the wall reaches) and
    the packings."""
    out = {}
    with h5py.File(path, "r") as f:
        for name in sorted(k for k in f if k.startswith("case_")):
            g = f[name]
            d = float(g.attrs["diameter"])
            m = DEFAULT_MARGIN_DIAMETERS
            if "parameters/box/tube/diameter" in g:
                kind = "tube"
                size = float(g["parameters/box/tube/diameter"][()]) / d
                registry = _summary(g, "core_porosity")
                window = [float(v) / d for v in g.attrs["window_z"]]
                area = math.pi * (0.5 * size - clear) ** 2
                s, profiles = g["wall_distance"][()], g["porosity_radial"][()]
                drift = None
            else:
                kind = "box"
                size = float(g["parameters/box/lx"][()]) / d
                registry = _summary(g, "bulk_porosity")
                window = [float(v) / d for v in g["window"][0, 2]]
                area = (size - 2.0 * clear) ** 2
                s, profiles = g["x"][()] / d, g["porosity"][()]
                drift = _summary(g, "porosity_drift")
            core = core_from_profiles(kind, s, profiles, size, clear)
            bulk = summarize(core)
            if kind == "box":  # the folded x profile from the nearer x wall
                s_wall, wall_profiles = g["distance"][()] / d, g["porosity_folded"][()]
            else:
                s_wall, wall_profiles = s, profiles
            band = (s_wall >= m) & (s_wall < clear)
            edge = summarize(wall_profiles[:, band].mean(axis=1) - core)
            out[kind] = {"label": str(g.attrs["label"]), "size": size, "window": window,
                         "bulk": float(bulk.mean), "se": float(bulk.sem), "n": int(bulk.n),
                         "core_area": area, "clear": clear, "margin": m,
                         "registry": registry[0], "registry_se": registry[1],
                         "edge": float(edge.mean), "edge_se": float(edge.sem),
                         "drift": drift,
                         "loose_top": bool(g.attrs["loose_top_warning"]),
                         "seconds": float(np.sum(g["timing/build_seconds"][()])
                                          + np.sum(g["timing/analysis_seconds"][()]))}
    return out


def box_tube_sentence(pair: dict) -> tuple[float, float, str]:
    """(difference, its SE, the sentence) of the tube's bulk less the box's."""
    box, tube = pair["box"], pair["tube"]
    diff = tube["bulk"] - box["bulk"]
    se = math.hypot(box["se"], tube["se"])
    within = abs(diff) <= 2.0 * se
    verdict = ("consistent: within 2 standard errors of the difference" if within else
               "a difference beyond 2 standard errors of the difference")
    return diff, se, (
        f"The tube's {box['clear']:g} d core less the box's is {diff:+.5f} +/- {se:.1g} "
        f"({diff / se:+.1f} SE): {verdict}"
        + (f"; at this precision the bulk of sequential deposition does not depend on the shape "
           f"of the wall {box['clear']:g} d away." if within else
           " (a result to explain before relying on either).")
    )


def mixture_lines(path: Path) -> list[str]:
    """The section on check() of mixtures in tubes, from scripts/tube_mixture_checks.py's JSON."""
    if not path.exists():
        return [("Not run yet: `python scripts/tube_mixture_checks.py --json "
                f"{path.relative_to(ROOT)}`.")]
    data = json.loads(path.read_text())
    m = data["machine"]
    lines = [
        (f"From `{path.relative_to(ROOT)}`, written by `python scripts/tube_mixture_checks.py` "
         f"({data['date']}, {m['cpu']}, family/model {m['cpu_family_model']}, target "
         f"{m['host_target']}; times of one process, the machine shared). The paper's mixtures "
         "with K = 0, quasi-static: binary r1/r2 = 10 with 24 vol% fines, four fractions "
         "r1/r2 = 10, r1/r3 = 20, r1/r4 = 30 in equal volume fractions; r1 = 0.05, d = 0.1; "
         "each bed fills its tube until the first sphere that would stick out. Spheres by class, "
         "largest first."),
        "",
        "| mixture | D/d | H / d | seed | spheres | by class | build [s] | check [s] | check() |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    failures = []
    for row in data["beds"]:
        verdict = "ok" if row["ok"] else "FAILED: " + "; ".join(row["problems"])
        lines.append(f"| {row['mixture']} | {row['dd']:g} | {row['height_d']:g} | "
                     f"{row['seed']} | {row['n']} | {' / '.join(map(str, row['by_class']))} | "
                     f"{row['build_s']:.1f} | {row['check_s']:.2f} | {verdict} |")
        if not row["ok"]:
            failures.append(row)
    for row in failures:
        lines += ["", f"Failed: `{row['command']}`: {'; '.join(row['problems'])}."]
        for found in row.get("diagnosis", []):
            lines[-1] += (f" Sphere {found['sphere']} (r = {found['radius']:.6g}) rests on "
                          f"{found['text']}.")
    if failures:
        lines += ["", ("A bed that fails check() is an engine defect: each failure above names "
                       "its sphere and the command that rebuilds it.")]
    return lines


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
    layers = [wall_layer(c) for c in cases]
    fig, axes = plt.subplots(3, 1, figsize=(5, 6.0), dpi=100, sharex=True)
    for ax, key, label in ((axes[0], "min1_value", "first minimum"),
                           (axes[1], "min1_position", "its distance / d")):
        ax.errorbar(dd, [w[key].value for w in layers], yerr=[w[key].uncertainty for w in layers],
                    fmt="o", label="packbed, +/- uncertainty")
        ax.set_ylabel(label)
    wide = dd >= MUELLER_MIN_DD
    fine = [_extrema(np.linspace(0.0, 5.0, 5001), mueller(np.linspace(0.0, 5.0, 5001), x))
            for x in dd[wide]]
    axes[0].plot(dd[wide], [m["min1_value"] for m in fine], "s", mfc="none",
                 label="Mueller (1992), D/d >= 13")
    axes[1].plot(dd[wide], [m["min1_position"] for m in fine], "s", mfc="none")
    axes[0].legend(fontsize=7)
    axes[2].errorbar(dd, [w["nw"] for w in layers], yerr=[w["nw_se"] for w in layers], fmt="o",
                     label="n_w d^2 (spheres on the wall), +/- SE")
    axes[2].plot(dd, [w["nw_profile"] for w in layers], "x",
                 label="from the profile at the first point off the wall")
    axes[2].axhline(DENSE_LAYER, ls=":", c="k", label="dense monolayer, 2/sqrt(3)")
    axes[2].set_ylabel("n_w d^2")
    axes[2].set_ylim(0.0, 1.3)
    axes[2].legend(fontsize=7)
    axes[2].set_xscale("log")
    axes[2].set_xticks(dd, [f"{x:g}" for x in dd])
    axes[2].minorticks_off()
    axes[2].set_xlabel("D/d")
    fig.tight_layout()
    names.append("tubes-wall-layer.png")
    fig.savefig(FIGURES / names[2])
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


def _timing(compute: float, seconds: float | None, ranks: int) -> str:
    m = machine()
    return (f"Its packings took {compute:.0f} s of compute (build, check() and analysis, "
            f"summed over the ranks; {m['cpu']}, family/model {m['cpu_family_model']}, target "
            f"{m['host_target']}: the machine this script runs on, which the results file does "
            "not name)" + (f", the sweep {seconds:.0f} s of wall time on {ranks} ranks. "
                           if seconds else ". "))


def run_record(path: Path) -> tuple[float | None, int]:
    """(wall seconds, ranks) of the sweep that wrote a results file (its /run attributes; the
    wall time of its last session only if it was resumed)."""
    with h5py.File(path, "r") as f:
        attrs = f["run"].attrs if "run" in f else {}
        wall = float(attrs["wall_seconds"]) if "wall_seconds" in attrs else None
        return wall, int(attrs.get("n_ranks", 1))


def render(cases: list[dict], results: Path, seconds: float | None, ranks: int,
           pair: dict | None = None, pair_results: Path | None = None,
           pair_seconds: float | None = None, mixtures: Path = MIXTURE_CHECKS,
           pair_ranks: int | None = None) -> str:
    """docs/validation-tubes.md from the cases read from the results files (pair: the box and
    the tube of jobs/box-vs-tube.yaml, read_box_tube; mixtures: the check() JSON)."""
    compute = sum(c["seconds"] for c in cases)
    timing = _timing(compute, seconds, ranks)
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
         f"{MUELLER_MIN_DD:g}; shown where its damping is positive, D/d > 2.3). Distances in "
         "diameters from the wall."),
        "",
        ("| D/d | wall | first min at | first min | max at | max | Mueller: min at | min | "
         "max at | max |"),
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c, ours, theirs in rows:
        cells = [_cell(e[k], digits) for e in (ours, theirs)
                 for k, digits in (("min1_position", 2), ("min1_value", 3),
                                   ("max1_position", 2), ("max1_value", 3))]
        lines.append(f"| {c['dd']:g} | {c['profile'][0]:.4f} | " + " | ".join(cells) + " |")
    lines += ["", ("(-: no such extremum between the wall and the axis, or, for Mueller, no "
                   "positive damping.)")]
    lines += [
        "",
        _sentence_profiles(rows),
        "",
        "![mean porosity against D/d](validation/tubes-mean-porosity.png)",
        "",
        "![radial profiles](validation/tubes-radial-profiles.png)",
        "",
        *wall_layer_lines(cases),
        "",
        *box_tube_lines(pair, pair_results, pair_seconds, pair_ranks or ranks),
        "",
        "## check() on binary and four-fraction beds in tubes",
        "",
        *mixture_lines(mixtures),
        "",
        "## de Klerk's correlation",
        "",
        ("Not shown: anchors.md gives de Klerk's (AIChE J. 49 (2003) 2022) radial porosity "
         "correlation as recalled, to be checked against the paper before use, and a search of "
         "the stored reference texts (documentation, web pages, code) found no primary source "
         "of its formula to check it against (the `fluids` package, which has Benyahia & "
         "O'Neill's mean voidage, has no radial profile). It is not "
         "plotted until its constants are read from the paper."),
        "",
        ("Not yet: the inertial model in a tube (not implemented), D/d = 2 exactly (the engine "
         "stalls: wip/tube-dd2-reentry.patch), coordination numbers and a drift check in tubes, "
         "the check() failures of the four-fraction beds above."),
        "",
    ]
    return "\n".join(lines)


def wall_layer_lines(cases: list[dict]) -> list[str]:
    """The section on the wall layer against D/d."""
    lines = [
        "## The wall layer against D/d",
        "",
        ("From the same results file. First minimum of the mean radial profile (value, distance "
         "from the wall in d, and its depth below the bulk, the profile's mean from 3 d on, "
         "where the tube has such a region) with delete-group jackknife SEs over the packings "
         "(40 groups; the positions' +/- also holds the 0.02 d sampling's resolution). "
         "**n_w** is the number of spheres touching the wall (gap within 1e-9 d) with their "
         "centre in the window, per wall area pi D (z1 - z0), times d^2 "
         "(`tube_wall_contact_density` times d^2; +/- its SE over the packings); a dense "
         f"hexagonal monolayer on a flat wall has n_w = 2/sqrt(3) = {DENSE_LAYER:.4f}, and "
         "'share' is n_w over that. The last column is n_w again from the profile alone: the "
         "solid at the first point off the wall, 1 - eps(x), over the area one touching sphere "
         "covers of that coaxial cylinder (times rho/R; on a flat wall pi x (d - x), anchors.md). "
         "It equals n_w if only touching spheres reach within x of the wall, and exceeds it by "
         "what other spheres bring."),
        "",
        ("| D/d | first min | at [d] | depth below bulk | n_w d^2 | share of a dense layer | "
         "n_w d^2 from eps(x) |"),
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in cases:
        w = wall_layer(c)
        depth = w["min1_depth"]
        lines.append(
            f"| {c['dd']:g} | {w['min1_value'].value:.4f} +/- {w['min1_value'].se:.1g} | "
            f"{w['min1_position'].value:.3f} +/- {w['min1_position'].uncertainty:.1g} | "
            + (f"{depth.value:.4f} +/- {depth.se:.1g}" if np.isfinite(depth.value) else "-")
            + f" | {w['nw']:.4f} +/- {w['nw_se']:.1g} | {w['dense_share']:.3f} | "
            f"{w['nw_profile']:.4f} (x = {w['profile_x']:g} d) |")
    layers = [wall_layer(c) for c in cases]
    lo = min(layers, key=lambda w: w["nw"])
    hi = max(layers, key=lambda w: w["nw"])
    lines += [
        "",
        (f"n_w d^2 runs from {lo['nw']:.3f} to {hi['nw']:.3f} ({lo['dense_share']:.0%} to "
         f"{hi['dense_share']:.0%} of a dense layer): sequential deposition against a "
         "frictionless wall leaves the wall layer far from dense, which is why the first "
         "minimum is shallow (Mueller's poured beds: about 0.16 at D/d >= 13)."),
        "",
        "![the wall layer against D/d](validation/tubes-wall-layer.png)",
    ]
    return lines


def box_tube_lines(pair: dict | None, results: Path | None, seconds: float | None,
                   ranks: int) -> list[str]:
    """The section on a square box against a tube of the same cross-section."""
    lines = ["## A square box and a tube of the same cross-section", ""]
    if pair is None:
        return [*lines, "Not run yet (`jobs/box-vs-tube.yaml`)."]
    box, tube = pair["box"], pair["tube"]
    compute = box["seconds"] + tube["seconds"]
    sentence = box_tube_sentence(pair)[2]
    lines += [
        (f"From `{results.name}` (`jobs/box-vs-tube.yaml`: monodisperse, K = 0, quasi-static, "
         f"both 24 d high, the same window z = {box['window'][0]:g}-{box['window'][1]:g} d). "
         f"{_timing(compute, seconds, ranks)}Bulk = the porosity of the window's core "
         f"{box['clear']:g} d clear of the side walls, measured the same way in both, by the "
         "trapezoid rule on exact section porosities at 0.02 d, packing by packing: the box's "
         f"x profile (planes over the window's y range {box['clear']:g}-"
         f"{box['size'] - box['clear']:g} d) averaged over the same x range, the tube's radial "
         f"profile (coaxial cylinders) weighted by the radius from {box['clear']:g} d to the "
         f"axis. Beside it the registry's {box['margin']:g} d cores: the tube's "
         "`core_porosity`; the box's `bulk_porosity`, here 3 d clear of the x walls and, the "
         "window's y range being given, 4 d of the y walls. 'edge' is the wall profile's mean "
         f"from {box['margin']:g} to {box['clear']:g} d from the wall (the box's folded x "
         "profile, the tube's radial profile) less the 4 d core's porosity, +/- SE: how far "
         "the wall still reaches in."),
        "",
        (f"| container | size | {box['clear']:g} d core [d^2] | packings | bulk +/- SE | "
         f"{box['margin']:g} d core (registry) | edge - bulk | loose top? |"),
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for kind, size in (("box", f"L = {box['size']:g} d"),
                       ("tube", f"D = {tube['size']:.4g} d (area L^2)")):
        c = pair[kind]
        lines.append(f"| {kind} | {size} | {c['core_area']:.0f} | {c['n']} | "
                     f"{c['bulk']:.5f} +/- {c['se']:.1g} | {c['registry']:.5f} +/- "
                     f"{c['registry_se']:.1g} | {c['edge']:+.5f} +/- {c['edge_se']:.1g} | "
                     f"{'yes' if c['loose_top'] else 'no'} |")
    if box["drift"] is not None:
        lines += ["", (f"The box's porosity drifts across the window by {box['drift'][0]:+.5f} "
                       f"+/- {box['drift'][1]:.1g} (`porosity_drift`: slope times height of its "
                       "3 d core), so the window is not quite a steady bulk; the tube's window "
                       "is the same heights (tubes have no drift check yet), so the comparison is "
                       "like for like, but neither value is a strict bulk.")]
    lines += ["", ("From the wall profiles: between "
                   f"{box['margin']:g} and {box['clear']:g} d from the wall the porosity is "
                   f"{box['edge']:+.4f} +/- {box['edge_se']:.1g} (box) and {tube['edge']:+.4f} "
                   f"+/- {tube['edge_se']:.1g} (tube) off the {box['clear']:g} d core: the wall's "
                   f"layering still shows {box['margin']:g} d in, which is why the core is taken "
                   f"{box['clear']:g} d clear." if max(abs(box["edge"]) / box["edge_se"],
                                                     abs(tube["edge"]) / tube["edge_se"]) > 2.0
                   else "From the wall profiles: between "
                   f"{box['margin']:g} and {box['clear']:g} d from the wall the porosity is "
                   f"within 2 SE of the {box['clear']:g} d core in both.")]
    lines += ["", sentence]
    return lines


def tubes_block(cases: list[dict], pair: dict | None, results: Path,
                pair_results: Path | None) -> dict:
    """The "Tubes" section of docs/validation.md (docs/validation.json's "tubes" entry, which
    scripts/reproduce_paper.py renders and keeps): the headline numbers and a link."""
    files = f"`{results.name}`" + (f" and `{pair_results.name}`" if pair else "")
    lines = [
        (f"Generated by `python scripts/tube_validation.py` from {files} (`jobs/tube-dd.yaml`, "
         "`jobs/box-vs-tube.yaml`: monodisperse, K = 0, quasi-static); every table, figure and "
         "definition is in [validation-tubes.md](validation-tubes.md). Mean porosity of the "
         "window (the whole cross-section, wall layers in) against Benyahia & O'Neill's "
         "correlation of poured beds; the radial profile's first minimum against Mueller's "
         "correlation (stated for D/d >= 13); n_w: spheres touching the wall per wall area "
         "times d^2."),
        "",
        ("| D/d | mean porosity +/- SE | Benyahia & O'Neill | first min (at [d]) | Mueller's "
         "(at [d]) | n_w d^2 |"),
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for c in cases:
        w = wall_layer(c)
        fine = np.linspace(0.0, min(5.0, c["s"][-1]), 5001)
        theirs = _extrema(fine, mueller(fine, c["dd"]))
        mueller_text = (f"{theirs['min1_value']:.3f} ({theirs['min1_position']:.2f})"
                        if c["dd"] >= MUELLER_MIN_DD else "-")
        lines.append(
            f"| {c['dd']:g} | {c['window']:.4f} +/- {c['window_se']:.2g} | "
            f"{benyahia_oneill(c['dd']):.4f} | {w['min1_value'].value:.3f} "
            f"({w['min1_position'].value:.2f}) | {mueller_text} | {w['nw']:.3f} |")
    lines += ["", _sentence_mean(cases)]
    if pair:
        box, tube = pair["box"], pair["tube"]
        lines += ["", (f"Box against tube of the same cross-section (L = {box['size']:g} d, "
                       f"D = {tube['size']:.4g} d, window z = {box['window'][0]:g}-"
                       f"{box['window'][1]:g} d, core {box['clear']:g} d clear of the walls): "
                       f"box {box['bulk']:.5f} +/- {box['se']:.1g} ({box['n']} packings), "
                       f"tube {tube['bulk']:.5f} +/- {tube['se']:.1g} ({tube['n']} packings). "
                       + box_tube_sentence(pair)[2])]
    return {"title": "Tubes (issue 14)", "lines": lines}


def _reproduce_paper():
    """scripts/reproduce_paper.py as a module (its render of docs/validation.json)."""
    spec = importlib.util.spec_from_file_location("reproduce_paper",
                                                  ROOT / "scripts" / "reproduce_paper.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, module)  # its dataclasses look their module up there
    spec.loader.exec_module(sys.modules[spec.name])
    return sys.modules[spec.name]


def write_validation_block(block: dict, js: Path = VALIDATION_JSON,
                           md: Path = VALIDATION_MD) -> None:
    """Put the Tubes section into the report's JSON and render docs/validation.md from it."""
    report = json.loads(js.read_text())
    report["tubes"] = block
    text = _reproduce_paper().render(report)
    js.write_text(json.dumps(report, indent=1) + "\n")
    md.write_text(text)


def _run(config: Path, results: Path, ranks: int) -> None:
    """Sweep a job into its results file (resumable)."""
    subprocess.run(["mpiexec", "-n", str(ranks), sys.executable, "-m", "packbed.sweep",
                    str(config), "-o", str(results), "--resume"], check=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ranks", type=int, default=2)
    parser.add_argument("--results", type=Path, default=ROOT / "tube-dd.h5")
    parser.add_argument("--box-tube-results", type=Path, default=ROOT / "box-vs-tube.h5")
    parser.add_argument("--no-run", action="store_true", help="only write the report")
    args = parser.parse_args(argv)
    for config, results in ((CONFIG, args.results), (BOX_TUBE_CONFIG, args.box_tube_results)):
        if not results.exists():
            if args.no_run:
                parser.error(f"{results} does not exist (run without --no-run)")
            _run(config, results, args.ranks)
    cases = read_cases(args.results)
    pair = read_box_tube(args.box_tube_results)
    _plots(cases)
    (wall, ranks), (pair_wall, pair_ranks) = map(run_record, (args.results,
                                                              args.box_tube_results))
    DOC.write_text(render(cases, args.results, wall, ranks, pair, args.box_tube_results,
                          pair_wall, pair_ranks=pair_ranks))
    write_validation_block(tubes_block(cases, pair, args.results, args.box_tube_results))
    print(f"wrote {DOC.relative_to(ROOT)} and its figures from {args.results} and "
          f"{args.box_tube_results}, and the Tubes section of {VALIDATION_MD.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
