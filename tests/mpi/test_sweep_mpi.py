"""The sweep over all ranks gives what building each packing alone gives, number for number."""

from pathlib import Path

import numpy as np

from packbed import sweep
from packbed.config import expand_cases, load_config
from packbed.io import read_results

CONFIG = """\
name: mpi
replicas: 5
adhesion: {K: [0.0, 0.4]}
analysis: {n_points: 41}
"""


def test_sweep_equals_packings_built_one_by_one(ctx, shared_dir):
    config = Path(shared_dir) / "mpi.yaml"
    out = Path(shared_dir) / "mpi.h5"
    if ctx.is_root:
        config.write_text(CONFIG)
    ctx.all_true(True)
    assert sweep.main([str(config), "-o", str(out), "-q"]) == sweep.EXIT_OK
    if not ctx.is_root:
        return
    data = read_results(out)
    assert data["/run@attrs"]["n_ranks"] == ctx.size
    cfg = load_config(CONFIG)
    ranks = set()
    for case in expand_cases(cfg):
        g = f"/case_{case.index:03d}"
        ranks.update(data[f"{g}/timing/rank"].tolist())
        rows = [sweep.build_and_analyse(cfg, case, replica)[1]
                for replica in range(case.replicas)]
        for replica, arrays in enumerate(rows):
            assert data[f"{g}/porosity_z"][replica].tobytes() == arrays["porosity_z"].tobytes()
            assert data[f"{g}/n_spheres"][replica] == arrays["n_spheres"]
            assert data[f"{g}/seed_entropy"][replica].tolist() == [2016, case.index, replica]
        # The window and its figures follow from the packings alone.
        measured = sweep.measure(case, {n: np.stack([a[n] for a in rows])
                                        for n in sweep.BAND_ARRAYS},
                                 np.array([a["bed_top"] for a in rows]))
        for name in ("porosity", "bulk_porosity", "window", "wall_contact_density"):
            assert data[f"{g}/{name}"].tobytes() == measured.per_packing[name].tobytes(), name
        assert data[f"{g}@attrs"]["window_rule"] == measured.attrs["window_rule"]
        np.testing.assert_allclose(data[f"{g}/porosity_mean"],
                                   data[f"{g}/porosity"].mean(axis=0), rtol=1e-12)
    assert ranks == set(range(ctx.size))  # every rank computed some packings
