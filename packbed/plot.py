"""Pictures of packbed files: near-wall porosity profiles, height profiles, cross-sections.

    python -m packbed.plot RESULTS.h5 -o profile.png [--reference] [--xmax 5] [--fraction 0]
    python -m packbed.plot RESULTS.h5 -o height.pdf --height [--by-class]
    python -m packbed.plot BED.h5 -o section.png --section [--y 0.5]

matplotlib is an optional extra (pip install 'packbed[plot]'): it is imported only when a picture
is drawn, with the Figure class directly (no pyplot, no GUI backend), so importing this module
has no side effects. Every problem the user can fix is a PlotError with a one-line message.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from packbed.analysis import WINDOW_NO_PACKING
from packbed.io import PACKING_SCHEMA, RESULTS_SCHEMA, open_results
from packbed.packing import Box
from packbed.profiles import Window, fold, fraction_diameter, porosity_profile
from packbed.quantities import summary_names
from packbed.reference import mueller_porosity
from packbed.stats import summarize

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

EXIT_OK = 0
EXIT_USAGE = 2
FORMATS = (".png", ".pdf")
PNG_DPI = 150
DEFAULT_XMAX = 5.0  # wall-profile x range, in diameters
MATPLOTLIB_MISSING = "matplotlib is needed: pip install 'packbed[plot]'"
POROSITY_LABEL = r"porosity $\varepsilon$ [-]"
# Points of the Mueller curve over the plotted range (it oscillates about once per diameter).
_REFERENCE_POINTS = 1001
_BAND_ALPHA = 0.25
# Constrained layout's padding between a legend below the axes and the x label [in].
_LEGEND_PAD_INCHES = 0.055


class PlotError(Exception):
    """A picture that cannot be drawn from these inputs; the message is one line."""


def _new_figure(size: tuple[float, float]) -> Figure:
    """A pyplot-free Figure with constrained layout (savefig picks the Agg/PDF canvas itself)."""
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise PlotError(MATPLOTLIB_MISSING) from None
    return Figure(figsize=size, layout="constrained")


# ---------------------------------------------------------------------------------------------
# Reading


@contextlib.contextmanager
def _read(path) -> Iterator[tuple[Path, Mapping[str, Any]]]:
    """(path, its contents read on demand) of a packbed HDF5 file, closed on leaving, with
    one-line errors for bad inputs."""
    path = Path(path)
    if not path.is_file():
        raise PlotError(f"{path}: no such file")
    try:
        data = open_results(path)
    except OSError:
        raise PlotError(f"{path} is not an HDF5 file") from None
    with data:
        schema = data["/@attrs"].get("schema")
        if schema not in (RESULTS_SCHEMA, PACKING_SCHEMA):
            raise PlotError(f"{path} is not a packbed results or packing file "
                            f"(schema {schema!r})")
        yield path, data


@contextlib.contextmanager
def _read_results(path) -> Iterator[tuple[Path, Mapping[str, Any]]]:
    with _read(path) as (path, data):
        if data["/@attrs"]["schema"] != RESULTS_SCHEMA:
            raise PlotError(f"{path} is a packing file, not sweep results: draw it with "
                            "--section")
        yield path, data


def _mean_se(data: Mapping[str, Any], group: str, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(mean, standard error) of a summarised quantity of a case (packbed.quantities)."""
    mean, se, _ = summary_names(name)
    return data[f"{group}/{mean}"], data[f"{group}/{se}"]


def _has_summary(data: Mapping[str, Any], group: str, name: str) -> bool:
    """Whether a case holds the summary of that quantity (files of earlier versions may not)."""
    return f"{group}/{summary_names(name)[0]}" in data


def _case_groups(data: Mapping[str, Any], cases) -> list[str]:
    """HDF5 group names of the chosen case indices (default all), refusing unknown ones."""
    n_cases = int(data["/@attrs"]["n_cases"])
    chosen = range(n_cases) if cases is None else [int(i) for i in cases]
    for index in chosen:
        if not 0 <= index < n_cases:
            raise PlotError(f"unknown case {index}: the file has cases 0..{n_cases - 1}")
    groups = [f"/case_{index:03d}" for index in chosen]
    empty = [g for g in groups if data[f"{g}@attrs"].get("window_rule") == WINDOW_NO_PACKING]
    if empty and (cases is not None or len(empty) == len(groups)):
        raise PlotError(f"case {_label(data, empty[0])}: all its packings failed, there is "
                        f"nothing to draw (see {empty[0]}/failures)")
    return [g for g in groups if g not in empty]


def _unit(data: Mapping[str, Any]) -> str:
    """The name of the file's length unit (the config's length_unit; L when not given)."""
    return str(data["/@attrs"].get("length_unit", "L"))


def _label(data: Mapping[str, Any], group: str) -> str:
    return str(data[f"{group}@attrs"]["label"])


def _legend_label(data: Mapping[str, Any], group: str) -> str:
    """A case's legend entry: label, packings, and what the sweep found wrong with its window
    (files of earlier versions carry no verdicts)."""
    attrs = data[f"{group}@attrs"]
    text = f"{attrs['label']} ({attrs.get('n_analysed', attrs['replicas'])} packings)"
    given = "given " if attrs.get("window_rule") == "given" else ""
    verdicts = [("no steady range: the dashes are not a bulk value",
                 attrs.get("window_rule") == "no steady range"),
                (f"{given}window in the loose top: not a bulk value",
                 bool(attrs.get("loose_top_warning", False))),
                ("porosity drifts with height", bool(attrs.get("drift_warning", False))),
                ("segregating", bool(attrs.get("segregation_warning", False)))]
    found = [v for v, flagged in verdicts if flagged]
    return text + (f" [{'; '.join(found)}]" if found else "")


def _diameter(data: Mapping[str, Any], group: str, fraction: int) -> float:
    """Diameter of size fraction ``fraction`` of a case (0 the largest)."""
    radii = data.get(f"{group}/parameters/sizes/radii")
    if radii is None:  # log-normal sizes: one continuous distribution, scaled by r_max
        if fraction != 0:
            raise PlotError(f"fraction {fraction}: case {_label(data, group)} has log-normal "
                            "sizes, only fraction 0 (the largest radius)")
        return float(data[f"{group}@attrs"]["diameter"])
    count = np.unique(radii).size
    if not 0 <= fraction < count:
        raise PlotError(f"fraction {fraction}: case {_label(data, group)} has size fractions "
                        f"0..{count - 1} (0 the largest)")
    return fraction_diameter(radii, fraction)


def _box(data: Mapping[str, Any], group: str) -> Box:
    """The container of a case of a results file, or of a packing file (group "")."""
    box = f"{group}/parameters/box"
    if f"{box}/lx" not in data:
        where = f"case {int(group[-3:])}" if group else "the packing"
        raise PlotError(f"{where} is in a tube: this picture is drawn for a box only (a tube's "
                        "radial profile: the default picture)")
    return Box(*(float(data[f"{box}/{k}"]) for k in ("lx", "ly", "height")))


def _is_tube(data: Mapping[str, Any], group: str) -> bool:
    """Whether a case of a results file is in a tube (its profile is radial)."""
    return f"{group}/wall_distance" in data


def _bulk(data: Mapping[str, Any], group: str) -> float:
    """The porosity a case's dashed line shows: the box's bulk, a tube's window porosity."""
    name = "window_porosity" if _is_tube(data, group) else "bulk_porosity"
    return float(_mean_se(data, group, name)[0])


def _simulated_bulk(data: Mapping[str, Any], group: str) -> float:
    """The case's bulk porosity, clear of the walls, that --reference-bulk rescales Mueller's
    curve to: the box's bulk, a tube's core (its window porosity where it has no core, D <= 6
    d)."""
    if _is_tube(data, group):
        core = float(_mean_se(data, group, "core_porosity")[0])
        return core if np.isfinite(core) else _bulk(data, group)
    return _bulk(data, group)


def _window_z(data: Mapping[str, Any], group: str) -> np.ndarray:
    """A case's window [z0, z1]."""
    if _is_tube(data, group):
        return np.asarray(data[f"{group}@attrs"]["window_z"])
    return data[f"{group}/window"][0, 2]


def _folded_walls(box: Box) -> str:
    """The walls a profile of box is folded over, for labels: "x = 0 and x = lx"."""
    return " and ".join(w.description for w in box.walls if w.axis == box.profile_axis)


def _require_particles(path: Path, data: Mapping[str, Any], group: str) -> None:
    if f"{group}/particles@attrs" not in data:
        raise PlotError(f"{path} holds no particles: rerun the sweep with "
                        "output: {save_particles: true}")


def _particles(data: Mapping[str, Any], group: str, replica: int) -> dict[str, Any]:
    """Saved spheres (centers, radii, size_class) of one packing of a case."""
    replicas = int(data[f"{group}@attrs"]["replicas"])
    if not 0 <= replica < replicas:
        raise PlotError(f"unknown replica {replica}: case {_label(data, group)} has replicas "
                        f"0..{replicas - 1}")
    prefix = f"{group}/particles/r{replica:06d}"
    if f"{prefix}/centers" not in data:
        raise PlotError(f"replica {replica} of case {_label(data, group)} failed: it has no "
                        f"spheres (see {group}/failures)")
    return {name: data[f"{prefix}/{name}"] for name in ("centers", "radii", "size_class")}


def _wall_profile(data: Mapping[str, Any], group: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(distance from the nearer wall [L], mean, SE) of a case's folded porosity profile.

    The stored folded profile when the sweep had fold: true, else the stored profiles folded
    here with the same statistics.
    """
    if _has_summary(data, group, "porosity_folded"):
        return (data[f"{group}/distance"], *_mean_se(data, group, "porosity_folded"))
    _, length = _box(data, group).profile_walls
    folded = fold(data[f"{group}/x"], data[f"{group}/porosity"], length)
    summary = summarize(folded.values)
    return folded.distance, summary.mean, summary.sem


def _height_profile(data: Mapping[str, Any], group: str
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(z [L], mean, SE) of a case's porosity along z: stored by the sweep, or (files written
    before it stored one) from the saved particles.

    Each packing is cut over its measuring window's x-y rectangle, at the spacing of its x
    profile, from the floor to the container height.
    """
    if _has_summary(data, group, "porosity_z"):
        return (data[f"{group}/z"], *_mean_se(data, group, "porosity_z"))
    box = _box(data, group)
    x = data[f"{group}/x"]
    n_points = max(2, round(box.height / (x[1] - x[0])) + 1)
    z = np.linspace(0.0, box.height, n_points)
    profiles = []
    for replica, bounds in zip(data[f"{group}/replica"], data[f"{group}/window"], strict=True):
        spheres = _particles(data, group, int(replica))
        window = Window(x0=bounds[0, 0], x1=bounds[0, 1], y0=bounds[1, 0], y1=bounds[1, 1])
        profiles.append(porosity_profile(spheres["centers"], spheres["radii"], box, z, axis="z",
                                         window=window))
    summary = summarize(np.stack(profiles))
    return z, summary.mean, summary.sem


# ---------------------------------------------------------------------------------------------
# Drawing


def _mean_with_band(ax: Axes, position, mean, se, label: str, bulk: float):
    """A case's mean curve, its +/-1 SE band and its dashed bulk line, in one colour.

    Returns the legend handle (curve over band). The bulk line's label starts with '_', so it
    stays out of the legend (one proxy entry explains the dashes).
    """
    (line,) = ax.plot(position, mean, lw=1.3, label=label)
    band = ax.fill_between(position, mean - se, mean + se, color=line.get_color(),
                           alpha=_BAND_ALPHA, lw=0)
    ax.axhline(bulk, color=line.get_color(), ls="--", lw=0.9, label=f"_bulk {label}")
    return line, band


def _legend(ax: Axes, handles: list, labels: list[str], dashes: str) -> None:
    from matplotlib.lines import Line2D

    handles = [*handles, Line2D([], [], color="0.35", ls="--", lw=0.9)]
    ax.legend(handles, [*labels, dashes], loc="upper left",
              bbox_to_anchor=(1.01, 1.0), fontsize="small")


def _legend_below(fig: Figure, handles: list, labels: list[str]) -> None:
    """A legend of many entries below the axes, the figure taller by the legend's height, so the
    axes keep the size they have beside a short legend instead of being squeezed by a long one."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    legend = fig.legend(handles, labels, loc="outside lower center",
                        ncols=2 if len(labels) > 1 else 1, fontsize="small")
    inches = legend.get_window_extent(FigureCanvasAgg(fig).get_renderer()).height / fig.dpi
    width, height = fig.get_size_inches()
    fig.set_size_inches(width, height + inches + _LEGEND_PAD_INCHES)


def _diameter_label(diameters: list[float], fraction: int, unit: str) -> str:
    which = "largest" if fraction == 0 else f"fraction {fraction}"
    if np.allclose(diameters, diameters[0], rtol=1e-12, atol=0.0):
        return f"d = {diameters[0]:.4g} {unit}, {which} spheres"
    return f"d of each case's {which} spheres"


def profile_figure(results, *, cases=None, fraction: int = 0, xmax: float = DEFAULT_XMAX,
                   reference: bool = False, reference_bulk: bool = False) -> Figure:
    """Porosity against distance from the wall (in diameters), one curve +/- SE per case.

    Each case is folded over its two walls (x = 0 and x = lx), with its bulk porosity dashed;
    ``reference`` adds Mueller's (1992) flat-wall correlation, ``reference_bulk`` one Mueller
    curve per case rescaled to the case's simulated bulk porosity.
    """
    if not xmax > 0.0:
        raise PlotError(f"xmax must be a positive number of diameters, got {xmax}")
    with _read_results(results) as (path, data):
        groups = _case_groups(data, cases)
        fig = _new_figure((9.0, 4.5))
        ax = fig.add_subplot()
        handles, labels, diameters = [], [], []
        for group in groups:
            label = _label(data, group)
            if _is_tube(data, group):  # the radial profile, in largest diameters already
                if fraction:
                    raise PlotError(f"case {int(group[-3:])} is in a tube: its radial profile is "
                                    "against the distance in largest diameters (no --fraction)")
                diameter = float(data[f"{group}@attrs"]["diameter"])
                s = data[f"{group}/wall_distance"]
                mean, se = _mean_se(data, group, "porosity_radial")
            else:
                diameter = _diameter(data, group, fraction)
                distance, mean, se = _wall_profile(data, group)
                s = distance / diameter
            # up to the first point past xmax, so the curve reaches the edge of the axes
            end = min(int(np.searchsorted(s, xmax, side="right")) + 1, s.size)
            bulk = _bulk(data, group)
            handles.append(_mean_with_band(ax, s[:end], mean[:end], se[:end], label, bulk))
            labels.append(_legend_label(data, group))
            diameters.append(diameter)
            if reference_bulk:
                s_ref = np.linspace(0.0, xmax, _REFERENCE_POINTS)
                (line,) = ax.plot(s_ref, mueller_porosity(s_ref, bulk=_simulated_bulk(data, group)),
                                  ls=":", lw=1.0,
                                  color=handles[-1][0].get_color(),
                                  label=f"Mueller (1992) at the bulk of {label}")
                handles.append(line)
                labels.append(line.get_label())
        if reference:
            s_ref = np.linspace(0.0, xmax, _REFERENCE_POINTS)
            (line,) = ax.plot(s_ref, mueller_porosity(s_ref), color="k", ls=":", lw=1.0,
                              label="Mueller (1992), flat wall")
            handles.append(line)
            labels.append(line.get_label())
        boxes = [g for g in groups if not _is_tube(data, g)]
        box_walls = f"mean of the walls {_folded_walls(_box(data, boxes[0]))}" if boxes else ""
        tube_dashes = "window porosity, wall layers in (dashed)"
        if not boxes:
            walls, dashes = "the tube wall, window porosity dashed", tube_dashes
        elif len(boxes) == len(groups):
            walls, dashes = box_walls, "bulk porosity (dashed)"
        else:
            walls = f"{box_walls} (boxes), the tube wall (tubes)"
            dashes = "dashed: bulk porosity of a box, window porosity (wall layers in) of a tube"
        _finish_axes(ax, xmax, f"distance from the wall $s/d$ [diameters; "
                     f"{_diameter_label(diameters, fraction, _unit(data))}]",
                     f"{path.name}: {walls}, band $\\pm$1 SE", handles, labels, dashes)
        return fig


def _finish_axes(ax, xmax: float, xlabel: str, title: str, handles, labels,
                 dashes: str = "bulk porosity (dashed)") -> None:
    """Range, labels, title and legend shared by the profile pictures."""
    ax.set_xlim(0.0, xmax)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(POROSITY_LABEL)
    ax.set_title(title, fontsize="medium")
    _legend(ax, handles, labels, dashes)


def height_figure(results, *, cases=None, fraction: int = 0, by_class: bool = False) -> Figure:
    """Porosity against height above the floor (in diameters), one curve +/- SE per case, the
    window's z range dotted; with ``by_class`` the solid fraction of each size class instead
    (mixtures: where the fines went).

    The sweep's stored height profile (or, for older files, one computed from the saved
    particles); shows the ordered floor layers and the rough top that the window leaves out.
    """
    with _read_results(results) as (path, data):
        groups = _case_groups(data, cases)
        for group in groups:  # fail before any computing when neither profile nor particles exist
            if by_class and not _has_summary(data, group, "solid_fraction_z_by_class"):
                raise PlotError(f"{path}: case {int(group[-3:])} holds no height profile per "
                                "size class (one class, or written by an earlier packbed)")
            if not _has_summary(data, group, "porosity_z"):
                _require_particles(path, data, group)
        fig = _new_figure((9.0, 4.5))
        ax = fig.add_subplot()
        handles, labels, diameters, tops = [], [], [], []
        for group in groups:
            label = _label(data, group)
            diameter = _diameter(data, group, fraction)
            if by_class:
                z = data[f"{group}/z"]
                mean, se = _mean_se(data, group, "solid_fraction_z_by_class")
                radii = data.get(f"{group}/parameters/sizes/radii")
                for j in range(mean.shape[0]):
                    size = (f"r = {radii[j]:.4g} {_unit(data)}" if radii is not None
                            else f"radius bin {j}")
                    (line,) = ax.plot(z / diameter, mean[j], lw=1.3)
                    band = ax.fill_between(z / diameter, mean[j] - se[j], mean[j] + se[j],
                                           color=line.get_color(), alpha=_BAND_ALPHA, lw=0)
                    handles.append((line, band))
                    labels.append(f"{_legend_label(data, group)}: class {j}, {size}")
            else:
                z, mean, se = _height_profile(data, group)
                bulk = _bulk(data, group)
                handles.append(_mean_with_band(ax, z / diameter, mean, se, label, bulk))
                labels.append(_legend_label(data, group))
            colour = handles[-1][0].get_color()
            for edge in _window_z(data, group):
                ax.axvline(edge / diameter, color=colour, ls=":", lw=0.9)
            tops.append(z[-1] / diameter)
            diameters.append(diameter)
        xlabel = (f"height above the floor $z/d$ [diameters; "
                  f"{_diameter_label(diameters, fraction, _unit(data))}]; window dotted")
        if by_class:
            ax.set_xlim(0.0, max(tops))
            ax.set_xlabel(xlabel)
            ax.set_ylabel("solid fraction of the class [-]")
            ax.set_title(f"{path.name}: solid fraction of each size class in the planes z = const, "
                         "band $\\pm$1 SE", fontsize="medium")
            _legend_below(fig, handles, labels)
            return fig
        _finish_axes(ax, max(tops), xlabel,
                     f"{path.name}: porosity of the planes z = const in the window, band "
                     "$\\pm$1 SE",
                     handles, labels)
        return fig


def section_circles(centers, radii, y) -> tuple[np.ndarray, np.ndarray]:
    """(indices, section radii) of the spheres the plane y = const cuts: |y_c - y| < r."""
    c = np.asarray(centers, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    offset = c[:, 1] - y
    cut = np.flatnonzero(np.abs(offset) < r)
    return cut, np.sqrt(r[cut] ** 2 - offset[cut] ** 2)


def _class_label(radii: np.ndarray, unit: str) -> str:
    lo, hi = float(radii.min()), float(radii.max())
    return f"r = {hi:.3g} {unit}" if lo == hi else f"r = {lo:.3g}..{hi:.3g} {unit}"


def section_figure(path, *, y: float | None = None, case: int | None = None,
                   replica: int | None = None) -> Figure:
    """The discs a plane y = const cuts from one packing, coloured by size class, with walls.

    ``path``: a packing file (python -m packbed.pack) or a results file with saved particles,
    where ``case`` and ``replica`` (default 0 each) choose the packing. ``y`` defaults to the
    middle, ly / 2.
    """
    with _read(path) as (path, data):
        if data["/@attrs"]["schema"] == PACKING_SCHEMA:
            if case is not None or replica is not None:
                raise PlotError(f"{path} is a packing file: case and replica apply to results "
                                "files")
            box = _box(data, "")
            spheres = {name: data[f"/{name}"] for name in ("centers", "radii", "size_class")}
            title = path.name
        else:
            case, replica = case or 0, replica or 0
            (group,) = _case_groups(data, [case])
            _require_particles(path, data, group)
            box = _box(data, group)
            spheres = _particles(data, group, replica)
            title = f"{path.name}, {_label(data, group)}, replica {replica}"
        unit = _unit(data)
    lx, ly, height = box.lx, box.ly, box.height
    y = 0.5 * ly if y is None else float(y)
    if not 0.0 <= y <= ly:
        raise PlotError(f"y = {y} lies outside the container's [0, ly = {ly:g}]")
    from matplotlib.collections import EllipseCollection
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Patch

    size_class = np.asarray(spheres["size_class"], dtype=np.int64)
    classes = np.unique(size_class)
    legend_width = 2.0 if classes.size > 1 else 0.0
    fig = _new_figure((6.0 + legend_width, float(np.clip(5.5 * height / lx + 0.8, 3.0, 10.0))))
    ax = fig.add_subplot()
    cut, rho = section_circles(spheres["centers"], spheres["radii"], y)
    palette = np.array([to_rgba(f"C{k % 10}") for k in range(classes.max() + 1)])
    ax.add_collection(EllipseCollection(
        2.0 * rho, 2.0 * rho, np.zeros_like(rho), units="xy",
        offsets=spheres["centers"][cut][:, [0, 2]], offset_transform=ax.transData,
        facecolors=palette[size_class[cut]], edgecolors="0.15", linewidths=0.2))
    ax.plot([0.0, 0.0, lx, lx], [height, 0.0, 0.0, height], color="k", lw=1.5)
    pad = 0.02 * max(lx, height)
    ax.set_xlim(-pad, lx + pad)
    ax.set_ylim(-pad, height + pad)
    ax.set_aspect("equal")
    ax.set_xlabel(f"x [{unit}]")
    ax.set_ylabel(f"z [{unit}]")
    ax.set_title(f"{title}: plane y = {y:.4g} {unit} cuts {cut.size} of {size_class.size} spheres",
                 fontsize="medium")
    if classes.size > 1:
        ax.legend([Patch(facecolor=palette[k], edgecolor="0.15") for k in classes],
                  [f"class {k}: {_class_label(spheres['radii'][size_class == k], unit)}"
                   for k in classes], loc="upper left", bbox_to_anchor=(1.01, 1.0),
                  fontsize="small")
    return fig


def save_figure(fig: Figure, output, *, overwrite: bool = False) -> Path:
    """Write fig to output (.png or .pdf, from the suffix); an existing file needs overwrite."""
    output = _checked_output(output, overwrite)
    fig.savefig(output, format=output.suffix[1:], dpi=PNG_DPI)
    return output


def _checked_output(output, overwrite: bool) -> Path:
    output = Path(output)
    if output.suffix.lower() not in FORMATS:
        raise PlotError(f"{output}: the output must end in {' or '.join(FORMATS)}")
    if output.exists() and not overwrite:
        raise PlotError(f"{output} exists (use --overwrite to replace it)")
    return output


# ---------------------------------------------------------------------------------------------
# Command line


# Options that only some pictures use: option -> the pictures that take it.
_OPTION_PICTURES = {"xmax": ("profile",), "reference": ("profile",),
                    "reference_bulk": ("profile",), "fraction": ("profile", "height"),
                    "by_class": ("height",),
                    "y": ("section",), "replica": ("section",)}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m packbed.plot",
        description="Draw a packbed results file (porosity against distance from the wall, or "
                    "against height) or one packing's cross-section, as PNG or PDF.",
        epilog="Exit status: 0 written, 2 bad arguments or input file.")
    parser.add_argument("input", type=Path,
                        help="results file of python -m packbed.sweep (or, with --section, a "
                             "packing file of python -m packbed.pack)")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="FIG.png|FIG.pdf",
                        help="the picture; its suffix sets the format")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing picture")
    picture = parser.add_mutually_exclusive_group()
    picture.add_argument("--height", action="store_true",
                         help="porosity against height z (stored by the sweep; for files "
                              "of packbed < 0.2.0 computed from saved particles)")
    picture.add_argument("--section", action="store_true",
                         help="the spheres cut by a plane y = const, coloured by size class")
    parser.add_argument("--case", type=int, nargs="+", metavar="I",
                        help="cases to draw (default all; --section: one, default 0)")
    parser.add_argument("--fraction", type=int, metavar="I",
                        help="distances in diameters of size fraction I (default 0, the largest)")
    parser.add_argument("--xmax", type=float, metavar="S",
                        help=f"largest distance from the wall, in diameters (default "
                             f"{DEFAULT_XMAX:g})")
    parser.add_argument("--reference", action="store_true",
                        help="add Mueller's (1992) flat-wall correlation")
    parser.add_argument("--reference-bulk", action="store_true",
                        help="add Mueller's correlation rescaled to each case's bulk porosity")
    parser.add_argument("--by-class", action="store_true",
                        help="--height: the solid fraction of each size class (mixtures)")
    parser.add_argument("--y", type=float, metavar="Y",
                        help="--section: the plane's y [L] (default the middle, ly/2)")
    parser.add_argument("--replica", type=int, metavar="R",
                        help="--section of a results file: which packing (default 0)")
    return parser


def _figure(args: argparse.Namespace) -> Figure:
    picture = "section" if args.section else "height" if args.height else "profile"
    for option, pictures in _OPTION_PICTURES.items():
        if getattr(args, option) not in (None, False) and picture not in pictures:
            flag = "--" + option.replace("_", "-")
            raise PlotError(f"{flag} applies to {' and '.join(pictures)} pictures only")
    fraction = args.fraction or 0
    if picture == "profile":
        return profile_figure(args.input, cases=args.case, fraction=fraction,
                              xmax=DEFAULT_XMAX if args.xmax is None else args.xmax,
                              reference=args.reference, reference_bulk=args.reference_bulk)
    if picture == "height":
        return height_figure(args.input, cases=args.case, fraction=fraction,
                             by_class=args.by_class)
    if args.case is not None and len(args.case) > 1:
        raise PlotError("--section draws one packing: give one --case")
    case = None if args.case is None else args.case[0]
    return section_figure(args.input, y=args.y, case=case, replica=args.replica)


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments, draw the picture and write it; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        _checked_output(args.output, args.overwrite)
        output = save_figure(_figure(args), args.output, overwrite=args.overwrite)
    except PlotError as exc:
        print(f"packbed.plot: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    print(f"wrote {output}")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
