"""Reproduce Dyachenko & Dyachenko (2016) number by number: run the sweeps, write the report.

    python scripts/reproduce_paper.py [--quick] [--ranks N] [--out DIR] [--docs DIR]
                                      [--only RUN,...] [--replicas N] [--motion M,...]
                                      [--dry-run] [--write-reference PATH]

Each run is a job of jobs/ (or a variant of one: another window, slab profiles) written as a
derived config next to its results in --out (replicas overridden in --quick), and swept with
`mpiexec -n N python -m packbed.sweep CONFIG -o RUN.h5 --resume`: a finished results file is
reused, an interrupted one continued. Then DOCS/validation.json (every figure, from the results
files only), DOCS/validation.md (rendered from that JSON alone) and DOCS/validation/*.png.
--dry-run prints each sweep's own time estimate and their sum, and runs nothing.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import platform
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from packbed import __version__
from packbed.config import expand_cases, load_config
from packbed.features import (
    DEFAULT_BULK_FROM,
    DEFAULT_GROUPS,
    DEFAULT_TOLERANCE,
    ENVELOPE_FROM,
    FEATURES,
    feature_estimates,
)
from packbed.io import read_results
from packbed.profiles import DEFAULT_MARGIN_DIAMETERS
from packbed.reference import mixture_porosity
from packbed.steady import band_edges, steady_height

ROOT = Path(__file__).resolve().parents[1]
JOBS = ROOT / "jobs"
# Motion models in the report, one column each. When the config accepts motion: inertial,
# adding "inertial" here is the whole change.
MOTIONS = ("quasistatic",)
# A difference within this many SE is called agreement in the report's sentences.
AGREE_SE = 2.0
# Fewer packings than this decide no yes-or-no verdict: their SE has too few degrees of freedom
# (with 2 packings, one: 6 SE is then no stronger than a two-sided p of about 0.1).
VERDICT_PACKINGS = 5
# The paper's text, and the reference figures (anchors.md), quoted as sources.
PAPER_TEXT = "shared/seed/000_95ff19afd9cab07e.txt"
ANCHORS = "shared/reference/anchors.md"


@dataclass(frozen=True)
class Run:
    """One sweep of the report: a job of jobs/ with overrides, and its replicas in --quick."""

    name: str
    job: str
    quick_replicas: int  # 0: left out of --quick
    overrides: dict = field(default_factory=dict)
    about: str = ""
    figure: bool = False  # draw its profiles (docs/validation/RUN-MOTION.png)


RUNS = (
    Run("fig2", "fig2.yaml", 200, about="Fig. 2 as the paper: planes, dx = 0.01 d, window 3 d "
        "clear of the side walls", figure=True),
    Run("fig2-whole-width", "fig2.yaml", 200, {"analysis": {"window": {"y": [0.0, 1.0]}}},
        "planes spanning the whole width y = 0 to 1"),
    Run("fig2-slab-0.005", "fig2.yaml", 200, {"analysis": {"kind": "slab", "dx": 0.005}},
        "slabs of width 0.05 d"),
    Run("fig2-slab-0.01", "fig2.yaml", 200, {"analysis": {"kind": "slab", "dx": 0.01}},
        "slabs of width 0.1 d"),
    Run("fig2-slab-0.02", "fig2.yaml", 200, {"analysis": {"kind": "slab", "dx": 0.02}},
        "slabs of width 0.2 d"),
    Run("fig3", "fig3.yaml", 100, about="Fig. 3: K = 0, 0.2, 0.6, 1", figure=True),
    Run("fig4", "fig4.yaml", 4, about="Fig. 4: r1/r2 = 10, 24 vol% fines, K = 0 and 0.3",
        figure=True),
    # 7.6 million spheres and 2.2 GB a packing, 100 s each: the full report only.
    Run("four-fraction", "four-fraction.yaml", 0, about="four fractions, K = 0.3",
        figure=True),
    # About 5 million spheres a packing: 2 packings a reading, in --quick too.
    Run("four-fraction-readings", "four-fraction-readings.yaml", 2,
        about="four fractions in a 0.8 x 0.8 x 1 box, well mixed with K = 0.3 on all pairs, on "
        "sand only, K = 0, and fed as a filtration bed (a sand bed, then the fines onto it) with "
        "K = 0.3 on all pairs and on sand only", figure=True),
    Run("k-sweep", "k-sweep.yaml", 20, about="beyond the paper: K = 0 to 1 in a container 4 "
        "high", figure=True),
)
SENSITIVITY = ("fig2", "fig2-whole-width", "fig2-slab-0.005", "fig2-slab-0.01",
               "fig2-slab-0.02")

# The paper's numbers: (run, case label, figure, value, source). Positions in radii.
_FIG2 = ("fig2: line 79 of " + PAPER_TEXT)
PAPER = (
    ("fig2", "fig2", "wall", 1.0, _FIG2 + ": \"The porosity at the container wall is unity\""),
    ("fig2", "fig2", "min1_value", 0.38, _FIG2 + ": \"The porosity is minimal (0.38)\""),
    ("fig2", "fig2", "min1_position", 1.5, _FIG2 + ": \"at a distance of 1.5 particle radii\""),
    ("fig2", "fig2", "max1_value", 0.55, _FIG2 + ": \"and maximal (0.55)\""),
    ("fig2", "fig2", "max1_position", 2.0, _FIG2 + ": \"at a distance of two radii\""),
    ("fig2", "fig2", "period_minima", 2.0, _FIG2 + ": \"The period of fluctuations is equal to "
     "the particle diameter\""),
    ("fig2", "fig2", "period_maxima", 2.0, _FIG2 + ": the same sentence"),
    ("fig2", "fig2", "damping_length", 5.0, _FIG2 + ": \"fluctuations occur up to five "
     "particle radii\""),
    ("fig2", "fig2", "bulk_core", 0.42, _FIG2 + ": \"their amplitude descends to attain a "
     "porosity of 0.42\""),
    ("fig3", "fig3: K=1.0", "bulk_core", 0.85, ANCHORS + ": \"K = 1 (stick at first contact = "
     "ballistic deposition of spheres): packing fraction about 0.15\" (porosity 1 - 0.15)"),
    ("fig4", "fig4: K=0.0", "bulk_core", 0.25, "line 90 of " + PAPER_TEXT + ": \"the porosity "
     "stabilizes at a value of 0.25\" (curve 1, K = 0)"),
    ("fig4", "fig4: K=0.3", "bulk_core", 0.38, "line 90 of " + PAPER_TEXT + ": \"the porosity "
     "stabilizes at a value of 0.38\" (curve 2, K = 0.3)"),
    ("four-fraction", "four-fraction", "bulk_core", 0.23, "line 92 of " + PAPER_TEXT + ": \"the "
     "porosity abruptly descends from 1 at the container wall to 0.23\""),
)
# The literature's limits of the K sweep (anchors.md): (run, case label, figure, value, source).
LITERATURE = (
    ("k-sweep", "k-sweep: K=0.0", "bulk_core", 0.42, ANCHORS + ": Visscher & Bolsterli (1972), "
     "K = 0 sequential deposition: packing fraction about 0.58 (porosity 1 - 0.58)"),
    ("k-sweep", "k-sweep: K=1.0", "bulk_core", 0.85, ANCHORS + ": ballistic deposition (K = 1), "
     "packing fraction about 0.15 (porosity 1 - 0.15)"),
    ("k-sweep", "k-sweep: K=1.0", "coordination", 2.0, ANCHORS + ": ballistic deposition, mean "
     "contact number about 2"),
)
# The K sweep's table, and the figures drawn against K.
K_SWEEP_ROWS = ("bulk_core", "min1_value", "min1_depth", "damping_length", "coordination")

# The mixtures whose best porosity the linear packing model and Furnas' limit bound: (run, job,
# the paper's bulk porosity, its K); one size alone packs at each of MONO_POROSITIES (and at
# packbed's own monodisperse bulks at K = 0 and at that K, when their runs are in the report).
BOUND_MIXTURES = (("fig4", "fig4.yaml", 0.25, 0.0),
                  ("four-fraction", "four-fraction.yaml", 0.23, 0.3))
MONO_POROSITIES = (
    (0.42, ANCHORS + ": Visscher & Bolsterli, K = 0 sequential deposition"),
    (0.36, ANCHORS + ": random close packing (solid fraction 0.64), the densest random packing"),
)

# Figures that are lengths: reported in radii (the paper's unit); features.py gives diameters.
LENGTHS = {"min1_position", "max1_position", "min2_position", "max2_position", "period_minima",
           "period_maxima", "decay_length", "damping_length"}
TITLES = {
    "wall": "wall value", "min1_value": "first minimum", "min1_position": "its position [r]",
    "max1_value": "first maximum", "max1_position": "its position [r]",
    "min2_position": "second minimum at [r]", "max2_position": "second maximum at [r]",
    "period_minima": "period, minima [r]", "period_maxima": "period, maxima [r]",
    "decay_length": "envelope decay length [r]", "damping_length": "damping length [r]",
    "bulk": f"profile beyond {DEFAULT_BULK_FROM:g} d", "bulk_core": "bulk (window core)",
    "min1_depth": "first minimum's depth below the bulk", "coordination": "mean coordination",
}
ROWS = ("wall", "min1_value", "min1_position", "max1_value", "max1_position", "period_minima",
        "period_maxima", "decay_length", "damping_length", "min1_depth", "bulk", "bulk_core")


def load(path: Path) -> dict:
    """Everything of a results file (the report's only use of packbed.io)."""
    return read_results(path)


def cpu_model() -> str:
    """The CPU model name from /proc/cpuinfo (else what platform knows)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _merge(base: dict, override: dict) -> dict:
    out = dict(base)
    for key, value in override.items():
        out[key] = _merge(out.get(key, {}), value) if isinstance(value, dict) else value
    return out


def derived_config(run: Run, motion: str, out: Path, replicas: int | None) -> Path:
    """Write the run's config (job + overrides + motion + replicas) next to its results."""
    raw = yaml.safe_load((JOBS / run.job).read_text())
    raw = _merge(raw, run.overrides)
    if "dx" in run.overrides.get("analysis", {}):
        raw["analysis"].pop("n_points", None)
    raw["name"] = run.name
    raw["motion"] = motion
    if replicas is not None:
        raw["replicas"] = replicas
    path = out / f"{run.name}-{motion}.yaml"
    text = (f"# Derived by scripts/reproduce_paper.py from jobs/{run.job}: {run.about}\n"
            + yaml.safe_dump(raw, sort_keys=False))
    if not path.exists() or path.read_text() != text:
        path.write_text(text)
    load_config(path)  # the strict check, before any sweep starts
    return path


def _sweep_command(ranks: int, config: Path, *extra: str) -> list[str]:
    return ["mpiexec", "-n", str(ranks), sys.executable, "-m", "packbed.sweep", str(config),
            *extra]


def run_sweep(config: Path, output: Path, ranks: int) -> None:
    """Sweep one config (resumable: a finished file is reused, an interrupted one continued)."""
    cmd = _sweep_command(ranks, config, "-o", str(output), "--resume", "-q")
    print("+", " ".join(cmd), flush=True)
    status = subprocess.run(cmd, check=False).returncode
    if status:
        raise SystemExit(f"the sweep of {config} stopped with status {status}: run the script "
                         "again to resume it")


_SPAN = re.compile(r"about (\d+:\d\d:\d\d|[\d.]+ s)$")


def _seconds(span: str) -> float:
    if span.endswith(" s"):
        return float(span[:-2])
    h, m, s = (int(p) for p in span.split(":"))
    return 3600.0 * h + 60.0 * m + s


def dry_run(config: Path, ranks: int) -> float:
    """The sweep's own --dry-run estimate of its wall time on ``ranks`` ranks, in seconds."""
    cmd = _sweep_command(1, config, "--dry-run", "--ranks", str(ranks))
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    line = next(x for x in out.splitlines() if x.startswith("time, calibrated"))
    print(f"  {config.name}: {line}")
    return _seconds(_SPAN.search(line).group(1))


def _case_label(data: dict, group: str) -> str:
    return str(data[f"{group}@attrs"]["label"])


def _estimate(value, se) -> dict:
    return {"value": float(value), "se": float(se)}


def figures_of(path: Path) -> tuple[list[dict], dict]:
    """Per case of a results file: its label, parameters, window rule and every figure +/- SE;
    and the sweep's own timing (its last session's wall time and ranks, the compute summed)."""
    data = load(path)
    run = data["/run@attrs"]
    sweep = {"wall_seconds": float(run["wall_seconds"]), "ranks": int(run["n_ranks"]),
             "sessions": int(run["n_sessions"]), "compute_seconds": 0.0}
    cases = []
    for index in range(int(data["/@attrs"]["n_cases"])):
        group = f"/case_{index:03d}"
        attrs = data[f"{group}@attrs"]
        diameter = float(attrs["diameter"])
        found = feature_estimates(data[f"{group}/distance"], data[f"{group}/porosity_folded"],
                                  diameter=diameter)
        figures = {name: _estimate(e.value * (2.0 if name in LENGTHS else 1.0),
                                   e.uncertainty * (2.0 if name in LENGTHS else 1.0))
                   for name, e in found.items()}
        sweep["compute_seconds"] += float(np.sum(data[f"{group}/timing/build_seconds"])
                                          + np.sum(data[f"{group}/timing/analysis_seconds"]))
        figures["bulk_core"] = _estimate(data[f"{group}/bulk_porosity_mean"],
                                         data[f"{group}/bulk_porosity_se"])
        figures["coordination"] = _estimate(data[f"{group}/mean_coordination_mean"],
                                            data[f"{group}/mean_coordination_se"])
        window = data[f"{group}/window"][0]
        cases.append({
            "label": _case_label(data, group), "K": float(data[f"{group}/parameters/adhesion/K"]),
            "replicas": int(attrs["n_analysed"]), "diameter": diameter,
            "window_rule": str(attrs["window_rule"]),
            "window_z": [float(window[2, 0]), float(window[2, 1])],
            "bed_top": float(np.mean(data[f"{group}/bed_top"])),
            "max_profile_se": float(np.nanmax(data[f"{group}/porosity_folded_se"][1:])),
            **({"class_fraction": [float(x) for x in data[f"{group}/class_fraction_mean"]],
                "segregation_warning": bool(attrs["segregation_warning"])}
               if f"{group}/class_fraction_mean" in data else {}),
            "figures": figures})
    return cases, sweep


def _figure_png(results: Path, png: Path, paper: list[tuple[float, float]]) -> None:
    """A small PNG of a run's folded wall profiles (mean, band +/- 1 SE) against s / r, with
    the paper's points [(position in radii, porosity)] marked."""
    from matplotlib.figure import Figure

    data = load(results)
    fig = Figure(figsize=(6.0, 3.4), layout="constrained")
    ax = fig.add_subplot()
    for index in range(int(data["/@attrs"]["n_cases"])):
        group = f"/case_{index:03d}"
        s = data[f"{group}/distance"] / (0.5 * float(data[f"{group}@attrs"]["diameter"]))
        mean, se = data[f"{group}/porosity_folded_mean"], data[f"{group}/porosity_folded_se"]
        (line,) = ax.plot(s, mean, lw=1.0, label=_case_label(data, group))
        ax.fill_between(s, mean - se, mean + se, color=line.get_color(), alpha=0.3, lw=0)
    if paper:
        ax.plot(*zip(*paper, strict=True), "kx", label="the paper's numbers")
    ax.set_xlim(0.0, 10.0)
    ax.set_xlabel("distance from the wall [radii of the largest spheres]")
    ax.set_ylabel("porosity")
    ax.legend(fontsize="small")
    fig.savefig(png, dpi=100)


def _k_sweep_png(cases: list, png: Path, motion: str) -> None:
    """A small PNG of the K sweep's figures against K (+/- 1 SE), with the literature's limits
    (LITERATURE) marked."""
    from matplotlib.figure import Figure

    cases = sorted(cases, key=lambda c: c["K"])
    k = [c["K"] for c in cases]
    fig = Figure(figsize=(7.0, 5.0), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True).ravel()
    for ax, name in zip(axes, ("bulk_core", "min1_depth", "damping_length", "coordination"),
                        strict=True):
        ax.errorbar(k, [c["figures"][name]["value"] for c in cases],
                    [c["figures"][name]["se"] for c in cases], fmt="o-", ms=3, lw=1,
                    label=f"packbed ({motion})")
        limits = [(next(c["K"] for c in cases if c["label"] == label), value)
                  for run, label, n, value, _ in LITERATURE if n == name]
        if limits:
            ax.plot(*zip(*limits, strict=True), "kx", ms=8, label="literature (anchors.md)")
            ax.legend(fontsize="small")
        ax.set_ylabel(TITLES[name] if name != "damping_length" else "wall layer [r]",
                      fontsize="small")
    for ax in axes[2:]:
        ax.set_xlabel("adhesion coefficient K")
    fig.savefig(png, dpi=100)


def _height_png(results: Path, png: Path) -> None:
    """A small PNG of the core porosity per height band (mean +/- 1 SE) of a run's cases, each
    case's window drawn as a thick segment; the unit cube's top (z = 1) marked."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    data = load(results)
    fig = Figure(figsize=(6.0, 3.6), layout="constrained")
    ax = fig.add_subplot()
    n_cases = int(data["/@attrs"]["n_cases"])
    for index in range(n_cases):
        group = f"/case_{index:03d}"
        d = float(data[f"{group}@attrs"]["diameter"])
        edges = band_edges(DEFAULT_MARGIN_DIAMETERS * d,
                           float(data[f"{group}/parameters/box/height"]), d)
        z = 0.5 * (edges[1:] + edges[:-1])
        mean = data[f"{group}/bulk_porosity_bands_mean"]
        se = data[f"{group}/bulk_porosity_bands_se"]
        (line,) = ax.plot(z, mean, lw=1.0, label=_case_label(data, group),
                          color=colormaps["viridis"](index / max(1, n_cases - 1)))
        ax.fill_between(z, mean - se, mean + se, color=line.get_color(), alpha=0.3, lw=0)
        z0, z1 = data[f"{group}/window"][0, 2]
        inside = (z >= z0) & (z <= z1)
        ax.plot(z[inside], mean[inside], color=line.get_color(), lw=3.0, alpha=0.6)
    ax.axvline(1.0, color="k", ls=":", lw=1.0, label="top of the unit cube")
    ax.set_xlabel("height z [L] (thick: the steady window)")
    ax.set_ylabel("porosity of the core, per band")
    ax.legend(fontsize="x-small", ncol=3)
    fig.savefig(png, dpi=100)


def _fmt(value: float, se: float) -> str:
    if not math.isfinite(value):
        return "not found"
    if not math.isfinite(se):
        return f"{value:.3f} (no SE: some jackknife subsets lack it)"
    digits = 4 if se < 0.001 else 3
    return f"{value:.{digits}f} +/- {se:.{digits}f}"


def _difference(value: float, se: float, paper: float) -> tuple[str, str]:
    """(difference in SE units, a sentence on it)."""
    if not math.isfinite(value):
        return "", "packbed's profile has no such extremum"
    delta = value - paper
    if not math.isfinite(se):
        return "", f"packbed {'higher' if delta > 0 else 'lower'} by {abs(delta):.3f} (no SE)"
    if se == 0.0:
        same = abs(delta) < 1e-12
        return ("0" if same else "n/a"), ("identical" if same else
                                          f"packbed {'higher' if delta > 0 else 'lower'} by "
                                          f"{abs(delta):.3f} (no spread)")
    units = delta / se
    if abs(units) <= AGREE_SE:
        return f"{units:+.1f}", f"agrees within {AGREE_SE:g} SE"
    return (f"{units:+.1f}", (f"packbed {'higher' if delta > 0 else 'lower'} by "
            f"{abs(delta):.3f}"))


def filled_porosity(coarse: float, fines: float) -> float:
    """Porosity of a coarse bed of porosity ``coarse`` whose voids are filled by a fines bed of
    porosity ``fines`` (the fines' solid in the coarse voids only): coarse * fines."""
    return coarse * fines


def _mixture(job: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(radii, fractions) of a job's (first) case."""
    sizes = expand_cases(load_config(JOBS / job))[0].params.sizes
    return tuple(sizes.radii), tuple(sizes.fractions)


def _mono_porosities(runs: dict, motion: str) -> list[tuple[float, str, float]]:
    """(porosity, source, K) of one size alone: MONO_POROSITIES (K = 0, the dense limit), and
    packbed's own monodisperse bulks when their runs are in the report: fig2 (K = 0, the unit
    cube) and the K sweep at K = 0 and 0.3 (the four-fraction bed's K)."""
    monos = [(mono, source, 0.0) for mono, source in MONO_POROSITIES]
    own = [("fig2", "fig2", 0.0, "the unit cube")]
    own += [("k-sweep", f"k-sweep: K={k:.1f}", k, "4 high") for k in (0.0, 0.3)]
    for run, label, k, about in own:
        case = _find(runs, run, motion, label)
        if case is not None:
            monos.append((case["figures"]["bulk_core"]["value"],
                          f"packbed's {run} bulk ({motion}, K = {k:g}, {about})", k))
    return monos


def bound_table(runs: dict, motion: str) -> dict:
    """The least porosity a random packing of each mixture of BOUND_MIXTURES can reach by the
    linear packing model (Yu & Standish) and by Furnas' limit of infinitely different sizes
    (packbed.reference.mixture_porosity), at each mono porosity, against the paper's value."""
    monos = _mono_porosities(runs, motion)
    rows = []
    for run, job, paper, k in BOUND_MIXTURES:
        radii, fractions = _mixture(job)
        ratios = "/".join(f"{radii[0] / r:g}" for r in radii)
        for mono, source, _ in (m for m in monos if m[2] in (0.0, k)):
            lpm = mixture_porosity(radii, fractions, mono)
            ideal = mixture_porosity(radii, fractions, mono, ideal=True)
            verdict = (f"{'below' if paper < lpm else 'above'} the linear packing model by "
                       f"{abs(paper - lpm):.4f}")
            rows.append([f"{run} (jobs/{job})", ratios, "/".join(f"{x:g}" for x in fractions),
                         f"{mono:.4f}", source, f"{lpm:.4f}", f"{ideal:.4f}", f"{paper:g}",
                         verdict])
    # The filtration reading: a sand bed whose voids the fines fill, packed as they pack alone.
    radii, fractions = _mixture("four-fraction.yaml")
    fines = np.asarray(fractions[1:]) / np.sum(fractions[1:])
    paper = _paper("four-fraction", "bulk_core")
    reading = "four-fraction, filtration reading: the sand bed's voids filled with the fines"
    for mono, source, _ in monos:
        filled = filled_porosity(mono, mixture_porosity(radii[1:], fines, mono))
        ideal = filled_porosity(mono, mixture_porosity(radii[1:], fines, mono, ideal=True))
        verdict = (f"{'below' if filled > paper else 'above'} the linear packing model by "
                   f"{abs(paper - filled):.4f}")
        rows.append([reading, "/".join(f"{radii[0] / r:g}" for r in radii[1:]) + " (fines)",
                     "/".join(f"{x:.4g}" for x in fines) + " (fines)", f"{mono:.4f}", source,
                     f"{filled:.4f}", f"{ideal:.4f}", f"{paper:g}", verdict])
    return {"title": "The mixtures' bounds: linear packing model and Furnas' limit",
            "header": ["mixture", "r1/ri", "volume fractions", "mono porosity", "its source",
                       "linear packing model", "Furnas' limit (sizes infinitely apart)",
                       "paper", "the paper's value is"], "rows": rows}


def _comparison_rows(runs: dict, motion: str, table) -> list[list[str]]:
    """Rows of packbed against a reference number, for PAPER and LITERATURE entries."""
    rows = []
    for run, label, name, value, source in table:
        case = _find(runs, run, motion, label)
        if case is None:
            continue
        e = case["figures"][name]
        units, sentence = _difference(e["value"], e["se"], value)
        rows.append([label, TITLES[name], _fmt(e["value"], e["se"]), f"{value:g}", units,
                     sentence, source])
    return rows


def _closer(distances: dict) -> str:
    """Which motion model comes closer to the paper's number, given each one's (|packbed -
    paper|, SE); 'neither' when their distances differ by no more than AGREE_SE combined SEs."""
    if not distances:
        return "no model gives it"
    if len(distances) == 1:
        return f"only {next(iter(distances))} gives it"
    (best, (d0, se0)), (_, (d1, se1)) = sorted(distances.items(), key=lambda kv: kv[1][0])[:2]
    se = math.hypot(se0, se1) if math.isfinite(se0) and math.isfinite(se1) else math.nan
    if d1 - d0 <= 1e-12:
        return "neither: the same distance"
    if math.isfinite(se) and d1 - d0 <= AGREE_SE * se:
        return f"neither (their distances to it differ by less than {AGREE_SE:g} SE)"
    return f"{best}, by {d1 - d0:.3f}" + ("" if math.isfinite(se) else " (no SE)")


def motion_table(runs: dict, motions: list[str]) -> dict | None:
    """The paper's numbers under each motion model side by side, and which comes closer."""
    if len(motions) < 2:
        return None
    rows = []
    for run, label, name, value, _ in PAPER:
        cells, distances = [], {}
        for motion in motions:
            case = _find(runs, run, motion, label)
            if case is None:
                cells.append("not in this report")
                continue
            e = case["figures"][name]
            cells.append(_fmt(e["value"], e["se"]))
            if math.isfinite(e["value"]):
                distances[motion] = (abs(e["value"] - value), e["se"])
        rows.append([label, TITLES[name], f"{value:g}", *cells, _closer(distances)])
    return {"title": "Motion model: the paper's numbers under each model",
            "header": ["case", "figure", "paper", *motions, "closer to the paper"], "rows": rows}


def k_sweep_table(cases: list, motion: str) -> dict:
    """The K sweep: per K, the bulk, the first minimum and its depth, the wall layer's thickness
    (the damping length), the mean coordination and the window."""
    rows = [[f"{c['K']:g}"] + [_fmt(c["figures"][n]["value"], c["figures"][n]["se"])
                               for n in K_SWEEP_ROWS]
            + [f"{c['window_z'][0]:.4g} to {c['window_z'][1]:.4g} ({c['window_rule']})",
               str(c["replicas"])] for c in sorted(cases, key=lambda c: c["K"])]
    return {"title": f"Beyond the paper: K from 0 to 1 in a container 4 high ({motion})",
            "header": ["K", *(TITLES[n] for n in K_SWEEP_ROWS[:3]),
                       "wall-layer thickness (damping length) [r]", TITLES["coordination"],
                       "window z", "packings"], "rows": rows}


def height_table(runs: dict, motion: str) -> dict | None:
    """The container height a steady bulk needs, per K: the tall bed's steady window shows where
    the floor layers end and how deep the loose top is, and packbed.steady.steady_height turns
    them into the least bed height; the unit cube's verdict (fig3) beside it."""
    cases = runs.get(f"k-sweep-{motion}")
    if not cases:
        return None
    rows = []
    for c in sorted(cases, key=lambda c: c["K"]):
        d = c["diameter"]
        z0, z1 = c["window_z"]
        loose = c["bed_top"] - z1
        needed = steady_height(z0, loose, DEFAULT_MARGIN_DIAMETERS * d, d)
        cube = next((x for x in runs.get(f"fig3-{motion}", []) if x["K"] == c["K"]), None)
        rows.append([f"{c['K']:g}", c["window_rule"], f"{z0:.4g}", f"{loose:.4g}",
                     f"{c['bed_top']:.4g}", f"{needed:.4g}",
                     "not run" if cube is None else
                     f"{cube['window_rule']}, window z = {cube['window_z'][0]:.4g} to "
                     f"{cube['window_z'][1]:.4g}"])
    return {"title": f"The container height a steady bulk needs ({motion})",
            "header": ["K", "container 4 high: window rule", "floor layers up to z",
                       "loose top's depth below the mean bed top", "mean bed top",
                       "least bed height with a steady range (packbed.steady.steady_height)",
                       "the unit cube (fig3)"], "rows": rows}


def readings_table(runs: dict, motion: str) -> dict | None:
    """The four-fraction bed under each reading of K: its bulk against the paper's 0.23, the
    sand's share of the window's solid and whether the composition drifts with height."""
    rows = []
    for run in ("four-fraction-readings", "four-fraction"):
        for c in runs.get(f"{run}-{motion}", []):
            e = c["figures"]["bulk_core"]
            units, sentence = _difference(e["value"], e["se"], _paper("four-fraction",
                                                                     "bulk_core"))
            sand = c.get("class_fraction")
            rows.append([f"{run}: {c['label']}", _fmt(e["value"], e["se"]), units, sentence,
                         "n/a" if sand is None else f"{sand[0]:.3f}",
                         str(c.get("segregation_warning")), str(c["replicas"])])
    if not rows:
        return None
    return {"title": f"The four-fraction readings against the paper's 0.23 ({motion})",
            "header": ["reading", "bulk (window core)", "(packbed - 0.23)/SE", "difference",
                       "sand's share of the window's solid (0.25 if fed well mixed)",
                       "composition drifts with height", "packings"], "rows": rows}


def conclusion_table(runs: dict, motion: str) -> dict:
    """Which readings of the four-fraction bed can give the paper's 0.23 at all: the densest
    well-mixed bound, each simulated reading, and the filtration reading's estimate."""
    paper = _paper("four-fraction", "bulk_core")
    radii, fractions = _mixture("four-fraction.yaml")
    densest = min(mono for mono, _ in MONO_POROSITIES)
    bound = mixture_porosity(radii, fractions, densest)
    how = (f"linear packing model at mono porosity {densest:g} (random close packing); K > 0 "
           "only loosens a bed")
    rows = [["well mixed, any K", f"{bound:.4f}", how, "no" if bound > paper else "yes"]]
    for run in ("four-fraction-readings", "four-fraction"):
        for c in runs.get(f"{run}-{motion}", []):
            e = c["figures"]["bulk_core"]
            reach = e["value"] - AGREE_SE * e["se"] <= paper
            units = f"{(e['value'] - paper) / e['se']:+.1f} SE"
            if c["replicas"] < VERDICT_PACKINGS:
                verdict = (f"not decided ({units} from {c['replicas']} packings, too few for "
                           f"a verdict: at least {VERDICT_PACKINGS})")
            else:
                verdict = "yes" if reach else f"no: {units}"
            rows.append([f"{run}: {c['label']}", _fmt(e["value"], e["se"]),
                         f"simulated ({c['replicas']} packings)", verdict])
    k = next(m[3] for m in BOUND_MIXTURES if m[0] == "four-fraction")
    sand = _find(runs, "k-sweep", motion, f"k-sweep: K={k:.1f}")
    if sand is not None:
        mono = sand["figures"]["bulk_core"]["value"]
        fines = np.asarray(fractions[1:]) / np.sum(fractions[1:])
        filled = filled_porosity(mono, mixture_porosity(radii[1:], fines, mono))
        how = (f"estimate: packbed's mono bulk at K = {k:g} ({mono:.4f}) for the sand and in "
               "the fines' linear packing model, the fines in the sand's voids only")
        rows.append([f"filtration: a sand bed at K = {k:g}, its voids filled with the fines",
                     f"{filled:.4f}", how,
                     "yes (an estimate, not simulated)" if filled <= paper else "no"])
    return {"title": f"Which readings can give the paper's {paper:g} ({motion})",
            "header": ["reading", "porosity", "from", f"can it give {paper:g}?"],
            "rows": rows}


def build_report(runs: dict, meta: dict) -> dict:
    """The report's content: every table row as strings, from the runs' figures only."""
    tables = []
    for motion in meta["motions"]:
        rows = _comparison_rows(runs, motion, PAPER)
        tables.append({"title": f"The paper's numbers ({motion})",
                       "header": ["case", "figure", "packbed", "paper", "(packbed - paper)/SE",
                                  "difference", "paper's source"], "rows": rows})
        rows = _comparison_rows(runs, motion, LITERATURE)
        if rows:
            tables.append({"title": f"The literature's limits ({motion})",
                           "header": ["case", "figure", "packbed", "literature",
                                      "(packbed - literature)/SE", "difference", "source"],
                           "rows": rows})
        for run in ("fig2", "fig3", "fig4", "four-fraction", "four-fraction-readings"):
            cases = runs.get(f"{run}-{motion}")
            if cases is None:
                continue
            header = ["figure"] + [c["label"] for c in cases]
            rows = [[TITLES[name]] + [_fmt(c["figures"][name]["value"], c["figures"][name]["se"])
                                      for c in cases] for name in ROWS]
            rows.append(["mean coordination"] + [_fmt(c["figures"]["coordination"]["value"],
                                                      c["figures"]["coordination"]["se"])
                                                 for c in cases])
            rows.append(["packings"] + [str(c["replicas"]) for c in cases])
            rows.append(["largest SE of a profile point"] + [f"{c['max_profile_se']:.4f}"
                                                             for c in cases])
            rows.append(["window rule"] + [c["window_rule"] for c in cases])
            tables.append({"title": f"{run}, every figure ({motion})", "header": header,
                           "rows": rows})
        rows = []
        for run in SENSITIVITY:
            cases = runs.get(f"{run}-{motion}")
            if cases is None:
                continue
            f = cases[0]["figures"]
            about = next(r.about for r in RUNS if r.name == run)
            rows.append([run, about] + [_fmt(f[n]["value"], f[n]["se"]) for n in
                                        ("min1_value", "min1_position", "max1_value",
                                         "max1_position", "bulk")]
                        + [_difference(f[n]["value"], f[n]["se"], _paper("fig2", n))[0]
                           for n in ("min1_value", "max1_value")])
        if rows:
            tables.append({"title": f"Sensitivity of Fig. 2 to the measurement ({motion})",
                           "header": ["run", "profile", "first minimum", "at [r]",
                                      "first maximum", "at [r]", TITLES["bulk"],
                                      "minimum - paper [SE]", "maximum - paper [SE]"],
                           "rows": rows})
        tables.append(bound_table(runs, motion))
        extra = [readings_table(runs, motion), conclusion_table(runs, motion)]
        if runs.get(f"k-sweep-{motion}"):
            extra += [k_sweep_table(runs[f"k-sweep-{motion}"], motion),
                      height_table(runs, motion)]
        tables += [t for t in extra if t]
        trend = _trend(runs.get(f"fig3-{motion}"))
        if trend:
            tables.append({"title": f"Fig. 3: the paper's trends with K ({motion})",
                           "header": ["the paper says", "packbed", "figures"], "rows": trend})
    side_by_side = motion_table(runs, meta["motions"])
    if side_by_side:
        tables.append(side_by_side)
    return {"meta": meta, "runs": runs, "tables": tables}


def _trend(cases: list | None) -> list:
    """Rows on the paper's Fig. 3 claims (looser with K, faster damping with K), each step of K
    judged against the SE of its difference."""
    if not cases:
        return []
    cases = sorted(cases, key=lambda c: c["K"])
    out = []
    for name, claim, sign in (("bulk_core", "higher K gives a looser bed", 1.0),
                              ("decay_length", "higher K damps the oscillation faster", -1.0)):
        steps = []
        for a, b in itertools.pairwise(c["figures"][name] for c in cases):
            se = math.hypot(a["se"], b["se"])
            steps.append(sign * (b["value"] - a["value"]) / se if se > 0 else math.nan)
        if all(math.isfinite(t) and t > AGREE_SE for t in steps):
            verdict = "yes, at every step of K"
        elif any(math.isfinite(t) and t < -AGREE_SE for t in steps):
            verdict = "no: the opposite at some step"
        else:
            verdict = f"not resolved: some steps within {AGREE_SE:g} SE or without a figure"
        shown = ", ".join(
            f"{c['label']}: {_fmt(c['figures'][name]['value'], c['figures'][name]['se'])}"
            for c in cases)
        out.append([claim, verdict, f"{TITLES[name]}: {shown}"])
    return out


def _paper_points(run: str) -> list[tuple[float, float]]:
    """The paper's extrema of a run as (position [r], porosity) points for its figure."""
    points = {n: v for r, _, n, v, _ in PAPER if r == run}
    return [(points[f"{k}_position"], points[f"{k}_value"]) for k in ("min1", "max1")
            if f"{k}_value" in points]


def _paper(run: str, name: str) -> float:
    return next(value for r, _, n, value, _ in PAPER if (r, n) == (run, name))


def _find(runs: dict, run: str, motion: str, label: str) -> dict | None:
    for case in runs.get(f"{run}-{motion}", []):
        if case["label"] == label:
            return case
    return None


def preamble(meta: dict) -> list[str]:
    """The report's title, provenance, timing and definitions (kept in the JSON, as text)."""
    ranks = ", ".join(sorted({str(x["ranks"]) for x in meta["sweeps"].values()}))
    return [
        "# Validation: packbed against Dyachenko & Dyachenko (2016)",
        "",
        (f"Generated by `{meta['command']}` (packbed {meta['packbed_version']}): every number "
        "below is in `validation.json`, which the script wrote from the results files; do not "
        "edit by hand."),
        "",
        (f"Mode: {meta['mode']}. Motion models: {', '.join(meta['motions'])}. CPU: {meta['cpu']} "
        f"({meta['cores']} cores, shared). The sweeps took {meta['sweep_wall_seconds']:.0f} s "
        f"of wall time (their results files' `/run`, last session; ranks: {ranks}), "
        f"{meta['compute_seconds']:.0f} s of compute summed over packings; this invocation of "
        f"the script took {meta['seconds']:.0f} s on {meta['ranks']} rank(s) (start-up "
        "included, finished results reused)."),
        *(line for merged in meta.get("merged", []) for line in (
            "",
            (f"Merged in later by `{merged['command']}` (packbed {merged['packbed_version']}, "
             f"{merged['date']}, CPU {merged['cpu']}, {merged['cores']} cores; "
             f"{merged['seconds']:.0f} s on {merged['ranks']} rank(s)): the runs "
             f"{', '.join(merged['runs'])}, recomputed from their configs in place of the "
             "earlier ones (the other runs' numbers are those of the invocations before)."))),
        "",
        "## Definitions",
        "",
        ("Figures are measured on each case's mean folded profile (`porosity_folded`, both walls "
        "x = 0 and x = lx against the distance from the nearer); SEs are delete-group jackknife "
        f"SEs over the packings ({DEFAULT_GROUPS} groups, `packbed/features.py`). First "
        "minimum: the lowest point within one diameter of the wall; first maximum: the highest "
        "within one diameter after it; the second ones alike; positions refined by the parabola "
        "through the three points around the extreme point, their SEs combined with the "
        "profile's sampling resolution dx/sqrt(12) (the first maximum is a cusp, whose parabola "
        "vertex moves with dx). Periods: spacing of the first two "
        f"minima, and of the first two maxima. Profile beyond {DEFAULT_BULK_FROM:g} d: the mean "
        f"profile's average from {DEFAULT_BULK_FROM:g} diameters on. Envelope: ln of the r.m.s. "
        "deviation from that value over one diameter (less the noise's share), fitted by a line "
        f"over windows starting from {ENVELOPE_FROM:g} d to {DEFAULT_BULK_FROM - 1:g} d; decay "
        "length = -1/slope; damping length = where the fitted envelope reaches "
        f"{DEFAULT_TOLERANCE:g}. Bulk (window core): the sweep's `bulk_porosity` (its steady "
        "window, clear of the side walls), with its SE. Lengths in sphere radii r (the largest "
        f"spheres' for mixtures), as in the paper. 'Agrees' means within {AGREE_SE:g} SE."),
        "",
        ("Beyond the paper's figures: first minimum's depth = profile beyond "
        f"{DEFAULT_BULK_FROM:g} d - first minimum (jackknifed as one figure); wall-layer "
        "thickness = the damping length; mean coordination = contacts per sphere (spheres, "
        "walls, floor) whose centre lies in the window. The least bed height with a steady "
        "range is `packbed.steady.steady_height`: the fewest bands of the steady-range test "
        "whose reference bands (their second quarter) lie above the floor layers and below the "
        "loose top, as the 4-high bed's steady window shows them (its packings resolve them; "
        "more packings resolve smaller departures; a unit cube may still pass its own test, "
        "whose reference bands lie lower, where the tall bed's plateau higher up says more "
        "height is needed). Mixture bounds "
        "(`packbed.reference.mixture_porosity`): the linear packing model of Yu & Standish "
        "(1991) with the interaction functions of Yu, Zou & Standish (1996), every size alone "
        "packing at the mono porosity given; Furnas' limit: the same with sizes infinitely "
        "apart (fines fill the coarser voids exactly). The filtration reading's estimate: a "
        "sand bed of the mono porosity whose voids the fines fill, packed as they pack alone "
        "(no loosening by the sand's surfaces: optimistic), porosity = sand's x fines'."),
        "",
    ]


def render(report: dict) -> str:
    """docs/validation.md from the report's JSON alone (the test renders it again)."""
    meta = report["meta"]
    lines = list(meta["preamble"])
    for table in report["tables"]:
        lines += [f"## {table['title']}", "", "| " + " | ".join(table["header"]) + " |",
                  "| " + " | ".join("---" for _ in table["header"]) + " |"]
        lines += ["| " + " | ".join(row) + " |" for row in table["rows"]]
        lines.append("")
    tubes = report.get("tubes")
    if tubes:  # written by scripts/tube_validation.py, kept by main (earlier_tubes)
        lines += [f"## {tubes['title']}", "", *tubes["lines"], ""]
    lines += ["## Figures", ""]
    lines += [f"![{name}](validation/{name}.png)" for name in meta["figures"]]
    lines += ["", "## Companion reports", ""]
    lines += [f"- {item}" for item in COMPANIONS]
    lines += ["", "## Not in this report yet", ""]
    lines += [f"- {item}" for item in meta["missing"]]
    return "\n".join(lines) + "\n"


# Reports of their own, each written by its script from its job's results file.
COMPANIONS = (
    ("Motion model, bulk porosity against the drop height (dry, the Fig. 2 bed, inertial model "
     "released h above the bed or at the top, beside the quasi-static model): "
     "[validation-drop-height.md](validation-drop-height.md), by `python scripts/drop_height.py` "
     "(jobs/drop-height.yaml)"),
    ("Tubes, mean porosity against D/d and radial profiles against the literature: "
     "[validation-tubes.md](validation-tubes.md), by `python scripts/tube_validation.py` "
     "(jobs/tube-dd.yaml)"),
)


MISSING = (
    ("the four-fraction readings at full size: four-fraction-readings uses a 0.8 x 0.8 x 1 box "
     "and 2 packings a reading (the full report's four-fraction run is the unit cube, K = 0.3 "
     "on all pairs)"),
)
# Why a run may be missing under a motion model (none: the invocations' --only or --quick).
MISSING_BECAUSE = {
    "inertial": ("the inertial model is far slower than the quasi-static one (docs/inertial.md "
                 "gives both speeds, side by side): a packing of millions of spheres would "
                 "take hours"),
}


def _missing(results: dict, motions: list[str]) -> list[str]:
    """What the report leaves out: the later slices, and each run it has no results of under
    each of its motion models."""
    out = list(MISSING)
    for motion in motions:
        skipped = [r.name for r in RUNS if f"{r.name}-{motion}" not in results]
        if skipped:
            because = MISSING_BECAUSE.get(motion, "not in the invocations' --only; --quick "
                                          "leaves out four-fraction, 100 s and 2.2 GB a packing")
            out.append(f"{motion}: the runs {', '.join(skipped)} ({because})")
    return out


def earlier_tubes(docs: Path) -> dict | None:
    """The "tubes" entry of the report in docs (scripts/tube_validation.py writes it from the
    tube results files, which this script does not run), to keep it in a regenerated report."""
    path = docs / "validation.json"
    if not path.exists():
        return None
    return json.loads(path.read_text()).get("tubes")


def reference_numbers(runs: dict) -> dict:
    """Every figure +/- SE by 'run/case/figure', for --write-reference and the test."""
    return {f"{run}/{case['label']}/{name}": e for run, cases in sorted(runs.items())
            for case in cases for name, e in case["figures"].items()}


def _merge_base(args: argparse.Namespace) -> dict:
    """The report that --merge adds this invocation's runs to (DOCS/validation.json), after
    checking that it was made in the same mode (its replicas) and that --only is given."""
    if not args.only:
        raise SystemExit("--merge recomputes the runs of --only and puts them into the report: "
                         "give --only RUN,...")
    path = args.docs / "validation.json"
    if not path.exists():
        raise SystemExit(f"--merge: there is no report at {path} to merge into")
    earlier = json.loads(path.read_text())
    if earlier["meta"]["mode"] != _mode(args):
        raise SystemExit(f"--merge: {path} was made in mode '{earlier['meta']['mode']}', this "
                         f"invocation's is '{_mode(args)}': their replicas would differ")
    return earlier


def _mode(args: argparse.Namespace) -> str:
    if args.replicas:
        return f"every run with {args.replicas} replicas (wider error bars than the paper's jobs)"
    if args.quick:
        return "quick, fewer replicas than the jobs (wider error bars)"
    return "full: the jobs' replicas"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer replicas (a laptop's report)")
    p.add_argument("--ranks", type=int, default=2, help="mpiexec -n N (default 2)")
    p.add_argument("--out", type=Path, default=ROOT / "validation-runs",
                   help="derived configs and results files (default: validation-runs/)")
    p.add_argument("--docs", type=Path,
                   help="where validation.md, validation.json, validation/*.png go (default "
                   "docs/, the committed report; required with --only or --replicas, whose "
                   "partial report must not replace it)")
    p.add_argument("--only", help="comma-separated runs (default all): "
                   + ", ".join(r.name for r in RUNS))
    p.add_argument("--replicas", type=int, help="replicas of every run (overrides --quick's)")
    p.add_argument("--motion", default=",".join(MOTIONS),
                   help=f"comma-separated motion models (default {','.join(MOTIONS)})")
    p.add_argument("--dry-run", action="store_true", help="print the sweeps' time estimates")
    p.add_argument("--merge", action="store_true",
                   help="recompute the runs of --only and put them into the report in --docs "
                   "(default docs/) in place of their earlier results, keeping its other runs; "
                   "the report then names every invocation that made it")
    p.add_argument("--write-reference", type=Path, metavar="PATH",
                   help="also write every figure +/- SE as JSON (the test's reference)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    names = args.only.split(",") if args.only else [r.name for r in RUNS]
    unknown = sorted(set(names) - {r.name for r in RUNS})
    if unknown:
        raise SystemExit(f"unknown run(s) {unknown}: choose from {[r.name for r in RUNS]}")
    if args.docs is None:
        if (args.only or args.replicas) and not args.merge:
            raise SystemExit("--only and --replicas make a partial report: give --docs DIR "
                             "(docs/validation.md is the whole report; it is not replaced), or "
                             "--merge to put the runs of --only into it")
        args.docs = ROOT / "docs"
    earlier = _merge_base(args) if args.merge else None
    motions = args.motion.split(",")
    runs = [r for r in RUNS if r.name in names and (r.quick_replicas or not args.quick
                                                    or args.only)]
    args.out.mkdir(parents=True, exist_ok=True)
    configs = {}
    for run in runs:
        for motion in motions:
            replicas = args.replicas or (run.quick_replicas if args.quick else None)
            configs[run.name, motion] = derived_config(run, motion, args.out, replicas)
    if args.dry_run:
        total = sum(dry_run(c, args.ranks) for c in configs.values())
        print(f"estimated: about {total / 3600:.2f} h on {args.ranks} rank(s) of "
              f"{cpu_model()} (the sweeps' --dry-run, summed)")
        return 0
    start = time.perf_counter()
    results = {}
    for (name, motion), config in configs.items():
        output = config.with_suffix(".h5")
        run_sweep(config, output, args.ranks)
        results[f"{name}-{motion}"] = output
    seconds = time.perf_counter() - start
    figures_dir = args.docs / "validation"
    figures_dir.mkdir(parents=True, exist_ok=True)
    pngs = []
    for (name, motion), config in configs.items():
        if next(r for r in runs if r.name == name).figure:
            _figure_png(config.with_suffix(".h5"), figures_dir / f"{name}-{motion}.png",
                        _paper_points(name))
            pngs.append(f"{name}-{motion}")
    measured = {key: figures_of(output) for key, output in results.items()}
    runs_figures = {key: cases for key, (cases, _) in measured.items()}
    for motion in motions:
        if f"k-sweep-{motion}" in runs_figures:
            _k_sweep_png(runs_figures[f"k-sweep-{motion}"],
                         figures_dir / f"k-sweep-{motion}-against-K.png", motion)
            _height_png(results[f"k-sweep-{motion}"],
                        figures_dir / f"k-sweep-{motion}-height.png")
            pngs += [f"k-sweep-{motion}-against-K", f"k-sweep-{motion}-height"]
    sweeps = {key: sweep for key, (_, sweep) in measured.items()}
    command = "python scripts/reproduce_paper.py " + " ".join(
        a if not a.startswith("/") else Path(a).name for a in (argv or sys.argv[1:]))
    this = {"command": command.strip(), "packbed_version": __version__,
            "date": time.strftime("%Y-%m-%d", time.gmtime()), "cpu": cpu_model(),
            "cores": os.cpu_count(), "ranks": args.ranks, "seconds": seconds,
            "runs": sorted(results)}
    if earlier is None:
        meta = {**this, "mode": _mode(args), "motions": motions, "sweeps": sweeps,
                "figures": pngs, "merged": []}
    else:
        # The earlier report's runs, with those of this invocation replacing or added to them.
        meta = dict(earlier["meta"])
        runs_figures = {**earlier["runs"], **runs_figures}
        meta["sweeps"] = {**meta["sweeps"], **sweeps}
        meta["figures"] = [*meta["figures"], *(p for p in pngs if p not in meta["figures"])]
        meta["merged"] = [*meta.get("merged", []), this]
        meta["motions"] = [*meta["motions"], *(m for m in motions if m not in meta["motions"])]
    meta.update({"sweep_wall_seconds": sum(x["wall_seconds"] for x in meta["sweeps"].values()),
                 "compute_seconds": sum(x["compute_seconds"] for x in meta["sweeps"].values()),
                 "groups": DEFAULT_GROUPS, "missing": _missing(runs_figures, meta["motions"]),
                 "features": list(FEATURES)})
    meta["preamble"] = preamble(meta)
    report = build_report(runs_figures, meta)
    tubes = earlier_tubes(args.docs)
    if tubes:
        report["tubes"] = tubes
    (args.docs / "validation.json").write_text(json.dumps(report, indent=1) + "\n")
    (args.docs / "validation.md").write_text(render(report))
    if args.write_reference:
        args.write_reference.parent.mkdir(parents=True, exist_ok=True)
        args.write_reference.write_text(
            json.dumps(reference_numbers(runs_figures), indent=1, sort_keys=True) + "\n")
    print(f"report: {args.docs / 'validation.md'}; sweeps took {seconds:.1f} s on {args.ranks} "
          f"rank(s) (this machine has {os.cpu_count()} cores; CPU {cpu_model()})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
