"""The sweep's measuring window on a bed with a deliberately loose top (issue 10).

K = 0.3 beds of spheres of diameter 0.8 in a column 12 x 12 x 16: their rough, loose top reaches
about 5 diameters down (loosest near the walls). The sweep's window must leave it out: its bulk
porosity and wall minimum equal, within their standard error, those of a hand-chosen interior
window (z = 2.4 to 8.0, 3 to 10 diameters above the floor; the bed top is near 15.7), which
the old rule (3 diameters below each packing's highest sphere) did not do. The hand-chosen
figures are computed directly with packbed.profiles, independently of the band arithmetic.
"""

import numpy as np
import pytest

from packbed import analysis, campaign
from packbed.config import expand_cases, load_config
from packbed.profiles import Window, bulk_porosity, default_window, fold, porosity_profile
from packbed.stats import summarize

REPLICAS = 24
CONFIG = f"""\
replicas: {REPLICAS}
box: {{lx: 12, ly: 12, height: 16}}
sizes: {{radii: [0.4]}}
adhesion: {{K: 0.3}}
analysis: {{n_points: 241}}
"""
INTERIOR = (2.4, 8.0)


@pytest.fixture(scope="module")
def loose_top():
    cfg = load_config(CONFIG)
    case = expand_cases(cfg)[0]
    built = [campaign.build_and_analyse(cfg, case, r) for r in range(REPLICAS)]
    rows = [a for _, a, _ in built]
    measured = analysis.measure(case, {n: np.stack([a[n] for a in rows])
                                    for n in analysis.BAND_ARRAYS},
                             np.array([a["bed_top"] for a in rows]))
    return case, [p for p, _, _ in built], measured


def _figures(case, packings, window_of):
    """Per packing: bulk porosity and the folded x profile in the window window_of(packing)."""
    box = (12.0, 12.0, 16.0)
    bulks, profiles = [], []
    for p in packings:
        window = window_of(p)
        bulks.append(bulk_porosity(p.centers, p.radii, box, window=window, margin=2.4))
        profiles.append(porosity_profile(p.centers, p.radii, box, case.positions(),
                                         window=window))
    return np.array(bulks), fold(case.positions(), np.stack(profiles), 12.0).values


def _paired(a, b):
    """Mean and SE of the per-packing difference a - b (the same packings in both)."""
    s = summarize(a - b)
    return float(s.mean), float(s.sem)


def test_the_window_leaves_out_the_loose_top(loose_top):
    case, packings, measured = loose_top
    assert measured.attrs["window_rule"] == "steady"
    assert measured.per_packing["window"][0, 2, 0] == pytest.approx(2.4)
    hand_bulk, hand_profile = _figures(
        case, packings, lambda p: Window(y0=2.4, y1=9.6, z0=INTERIOR[0], z1=INTERIOR[1]))
    ours_folded = fold(case.positions(), measured.per_packing["porosity"], 12.0)
    folded = ours_folded.values
    # the wall minimum: the first minimum of the mean profile, about 0.75 d from the wall
    near = np.flatnonzero((ours_folded.distance > 0.3) & (ours_folded.distance < 1.0))
    at = near[np.argmin(summarize(folded).mean[near])]
    for ours, hand in ((measured.per_packing["bulk_porosity"], hand_bulk),
                       (folded[:, at], hand_profile[:, at])):
        difference, se = _paired(ours, hand)
        assert abs(difference) < 3.0 * se, (difference, se)
    # The old rule, 3 diameters below each packing's highest sphere, is biased beyond its SE:
    # the comparison above can fail.
    old_bulk, old_profile = _figures(case, packings, lambda p: default_window(
        p.centers, p.radii, (12.0, 12.0, 16.0)))
    for old, hand in ((old_bulk, hand_bulk), (old_profile[:, at], hand_profile[:, at])):
        difference, se = _paired(old, hand)
        assert difference > 3.0 * se, (difference, se)


def test_the_window_does_not_drift(loose_top):
    _, _, measured = loose_top
    assert not measured.attrs["drift_warning"]
    s = summarize(measured.per_packing["porosity_drift"])
    assert abs(float(s.mean)) < 3.0 * float(s.sem)
