"""A feed in stages (sizes.stages): a bed of one stage's sizes, then the next stage's on it."""

import numpy as np
import pytest

from packbed.check import check
from packbed.config import expand_cases, load_config
from packbed.packing import Box, ConstantAdhesion, DiscreteSizes, PackingSpec, build_packing

BOX = Box(0.5, 0.5, 0.5)


def _staged(stages=(0, 1), k=0.0, max_overflows=200):
    return PackingSpec(sizes=DiscreteSizes((0.05, 0.01), (0.5, 0.5), stages=stages), box=BOX,
                       adhesion=ConstantAdhesion(k), max_overflows=max_overflows)


@pytest.mark.parametrize("seed", [1, 7])
def test_the_first_stage_is_the_bed_of_its_sizes_alone(seed):
    staged = build_packing(_staged(), np.random.default_rng(seed))
    alone = build_packing(PackingSpec(sizes=DiscreteSizes((0.05,), (1.0,)), box=BOX,
                                      max_overflows=200), np.random.default_rng(seed))
    first = staged.stage == 0
    n = alone.n_spheres
    # The stage-0 spheres come first, and are the sand-only bed sphere for sphere.
    assert first[:n].all()
    assert not first[n:].any()
    assert staged.centers[:n].tobytes() == alone.centers.tobytes()
    assert staged.radii[:n].tobytes() == alone.radii.tobytes()
    assert staged.stop_reason == "bed_full"
    assert staged.stage_counts().tolist() == [n, staged.n_spheres - n]


def test_the_fines_fed_onto_a_full_bed_run_down_its_pores_less_so_when_they_stick():
    floor_share = {}
    for k in (0.0, 0.3):
        packing = build_packing(_staged(k=k), np.random.default_rng(3))
        assert check(packing).problems == []
        fines = packing.stage == 1
        assert np.all(packing.radii[fines] == 0.01)
        assert np.all(packing.radii[~fines] == 0.05)
        assert fines.sum() > 10 * (~fines).sum()  # the coarse bed's pores take the fines
        floor_share[k] = np.mean(np.isclose(packing.centers[fines, 2], 0.01))
    # Through the coarse bed to the floor; with adhesion (sticking on the coarse spheres' upper
    # sides on the way down) fewer get that far (measured: 3.3 % and 1.9 % of the fines).
    assert floor_share[0.3] > 0.005
    assert floor_share[0.0] > 1.4 * floor_share[0.3]


def test_stages_given_in_reverse_feed_the_fines_first():
    packing = build_packing(_staged(stages=(1, 0), max_overflows=50), np.random.default_rng(2))
    stage = packing.stage
    assert np.all(np.diff(stage) >= 0)
    assert np.all(packing.radii[stage == 0] == 0.01)
    assert check(packing).problems == []


def test_a_stage_never_draws_another_stages_sizes():
    sizes = DiscreteSizes((0.05, 0.005, 0.0025, 0.002), (0.4, 0.3, 0.3, 0.0), stages=(0, 1, 1, 0))
    first, second = sizes.stage_cdfs()
    # The CDF's steps: classes outside the stage (and a zero fraction) have none.
    assert np.all(np.diff(np.concatenate([[0.0], first]))[[1, 2, 3]] == 0.0)
    assert first[0] == 1.0
    assert second[0] == 0.0
    assert second[3] == 1.0
    assert second[2] == 1.0
    assert np.isclose(second[1], 0.3 / 0.005**3 / (0.3 / 0.005**3 + 0.3 / 0.0025**3))
    # Without stages: the whole mixture, its last step exactly 1.
    whole = DiscreteSizes((0.05, 0.01), (0.5, 0.5)).stage_cdfs()
    assert len(whole) == 1
    assert whole[0][-1] == 1.0


@pytest.mark.parametrize(
    ("stages", "fractions", "words"),
    [
        ((0,), (0.5, 0.5), "sizes.stages: [0]"),
        ((0, 2), (0.5, 0.5), "stages numbered from 0 up with none left out (here 0 to 2)"),
        ((0, -1), (0.5, 0.5), "stage numbers >= 0"),
        ((0, 1), (1.0, 0.0), "a fraction above 0 in every feed stage (stage 1 has none)"),
    ],
)
def test_bad_stages_name_the_key_and_what_is_allowed(stages, fractions, words):
    with pytest.raises(ValueError, match="not allowed") as info:
        DiscreteSizes((0.05, 0.01), fractions, stages=stages)
    assert words in str(info.value)


def test_a_config_sweeps_over_feeds():
    cfg = load_config("""\
name: feeds
sizes: {radii: [0.05, 0.01], fractions: [0.5, 0.5], stages: [[0, 1], [0, 0]]}
""")
    cases = expand_cases(cfg)
    assert [c.packing_spec().sizes.stages for c in cases] == [(0, 1), (0, 0)]
    assert cases[1].packing_spec().sizes.n_stages == 1


def test_a_sweep_of_a_staged_feed_reports_its_composition_without_a_poured_mixture(tmp_path):
    from packbed import sweep
    from packbed.io import read_results

    config = tmp_path / "staged.yaml"
    config.write_text("""\
name: staged
replicas: 2
sizes: {radii: [0.05, 0.02], fractions: [0.5, 0.5], stages: [0, 1]}
box: {lx: 0.65, ly: 0.65, height: 0.65}
stopping: {max_overflows: 100}
analysis: {n_points: 41}
""")
    out = tmp_path / "staged.h5"
    assert sweep.main([str(config), "-o", str(out), "-q"]) == sweep.EXIT_OK
    data = read_results(out)
    assert data["/case_000/parameters/sizes/stages"].tolist() == [0, 1]
    lines = sweep.summary_lines(data, expand_cases(load_config(config.read_text())))
    composition = next(line for line in lines if "solids in the window by size class" in line)
    assert "(fed in stages [0, 1])" in composition
    assert "poured" not in composition
