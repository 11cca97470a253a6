"""The inertial model wired in (motion: inertial): selectable and stored like any parameter, its
support problem on the configurations that broke whole beds, and small beds through check()."""

import dataclasses

import numpy as np
import pytest

from packbed import params as tree
from packbed.check import check
from packbed.config import case_parameters, expand_cases, load_config
from packbed.kernels import inertial
from packbed.packing import (
    Box,
    ConstantAdhesion,
    DiscreteSizes,
    InertialMotion,
    PackingSpec,
    build_packing,
)

G = 9.81


def _carry(normals, pulls, curv=None):
    n = np.zeros((8, 3))
    n[: len(normals)] = normals
    count = len(normals)
    c = np.zeros(8)
    if curv is not None:
        c[:count] = curv
    p = np.zeros(8)
    p[:count] = np.asarray(pulls) * G
    return inertial.carrying_supports(n, count, c, p, G, 0, 0)


def test_a_side_wall_never_carries_alone_under_the_pull_of_a_leaving_sphere():
    """The jump across the box: a sphere touching the x wall and, from below, a sphere whose
    pull pressed it into the wall; the wall "carried" it alone and the circle was taken about
    centers[-1]. The sphere leaves the lower sphere under gravity, so it flies along the wall."""
    wall = (-1.0, 0.0, 0.0)
    below = (-0.6, 0.0, -0.8)  # the moving sphere is below and beside that sphere
    m, *_, az = _carry([below, wall], [0.3, 0.0])
    assert m == 0
    assert az == -G
    corner = [below, wall, (0.0, 1.0, 0.0)]
    m, i0, i1, _, _, _, _ = _carry(corner, [0.3, 0.0, 0.0])
    assert m == 0
    assert (i0, i1) == (-1, -1)


def test_the_support_problem_is_solved_where_the_first_version_found_no_subset():
    """Fig. 4 (K = 0.3, seed 0): at rest on two sideways supports and one below it; the first
    version (every pull acting) found no subset and the sphere failed. Now the carrying
    contacts have w_k = 0 and pushes >= 0, and the others w_k >= 0."""
    normals = np.array([(-0.939234788263, -0.304733409921, -0.158036582456),
                        (0.089520912032, 0.983713674797, -0.155863441275),
                        (0.529357105958, 0.23640791857, 0.814795894938)])
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    m, i0, i1, i2, ax, ay, az = _carry(normals, [0.3, 0.3, 0.3])
    assert m >= 1
    carrying = list((i0, i1, i2)[:m])
    w = normals @ np.array([ax, ay, az])
    for k in range(3):
        if k in carrying:
            assert abs(w[k]) <= 1e-9 * G
        else:
            assert w[k] >= -1e-9 * G
    # the net contact forces f_k (a = -g e_z + sum f_k n_k) leave every push N_k = f_k + K g >= 0
    f = np.linalg.lstsq(normals[carrying].T, np.array([ax, ay, az + G]), rcond=None)[0]
    assert np.all(f + 0.3 * G >= -1e-9 * G)


def test_motion_is_a_parameter_and_inertial_ones_stay_out_of_quasistatic_files():
    quasi = {p: v for p, v, _ in tree.parameters(PackingSpec())}
    assert quasi["motion"] == "quasistatic"
    assert not [p for p in quasi if p.startswith("inertial")]
    spec = PackingSpec(motion="inertial", inertial=InertialMotion(release="above_bed",
                                                                  release_height=0.1))
    stored = {p: v for p, v, _ in tree.parameters(spec)}
    assert stored["inertial.release"] == "above_bed"
    assert stored["inertial.release_height"] == 0.1
    with pytest.raises(ValueError, match=r"^inertial: \{g: 2\.0\} is not allowed: its defaults "
                                         r"unless motion is inertial \(motion is quasistatic"):
        PackingSpec(inertial=InertialMotion(g=2.0))  # only the keys given are named
    with pytest.raises(ValueError, match=r"^inertial\.release_height: 0\.1 is not allowed"):
        InertialMotion(release_height=0.1)
    cfg = load_config("replicas: 1\ncases:\n  - {motion: quasistatic}\n"
                      "  - {motion: inertial, inertial: {release: above_bed}}\n")
    cases = expand_cases(cfg)
    assert [c.packing_spec().motion for c in cases] == ["quasistatic", "inertial"]
    assert [p for p, _, _ in case_parameters(cases[0]) if p.startswith("inertial")] == []
    assert ("inertial.release", "above_bed") in [(p, v) for p, v, _ in
                                                 case_parameters(cases[1])]


@pytest.mark.parametrize("K", [0.0, 0.3])
@pytest.mark.parametrize("sizes", [DiscreteSizes((0.02,), (1.0,)),
                                   DiscreteSizes((0.02, 0.006), (0.7, 0.3))],
                         ids=["mono", "binary"])
def test_small_inertial_beds_in_a_narrow_box_pass_check(sizes, K):
    """Narrow boxes (walls and corners everywhere) released from the top: every bed passes
    check(), and the model's counters are in the packing."""
    spec = PackingSpec(sizes=sizes, box=Box(0.2, 0.2, 0.2), adhesion=ConstantAdhesion(K),
                       motion="inertial", max_spheres=1500)
    for seed in range(3):
        packing = build_packing(spec, np.random.default_rng(seed))
        check(packing).raise_if_failed()
        assert packing.counters["impacts"] > 0
        assert packing.n_spheres > 50


def test_a_quasistatic_bed_is_unchanged_by_the_wiring():
    """The quasi-static specialisation of deposit() prunes the inertial branch: same bed as a
    spec that never mentions motion."""
    spec = PackingSpec(sizes=DiscreteSizes((0.05,), (1.0,)), max_spheres=300)
    a = build_packing(spec, np.random.default_rng(4))
    b = build_packing(dataclasses.replace(spec, motion="quasistatic"), np.random.default_rng(4))
    assert np.array_equal(a.centers, b.centers)
    assert "impacts" not in a.counters


def test_the_rest_rule_fires_by_its_threshold_and_is_counted():
    """The rest rule (kinetic energy below rest_energy m g r on a statically stable set of
    contacts) ends a plastic collapse in a pocket early. In a Fig. 2 bed (r = 0.05, K = 0) it
    fires for a share of the spheres that falls with its threshold, never at 0, where impacts
    that stop the sphere dead and the speed rule (below REST_SPEED after an impact is none) end
    those collapses; each bed passes check()."""
    fired = {}
    for rest_energy in (1e-6, 1e-9, 0.0):
        spec = PackingSpec(sizes=DiscreteSizes((0.05,), (1.0,)), box=Box(1.0, 1.0, 1.0),
                           adhesion=ConstantAdhesion(0.0), motion="inertial",
                           inertial=InertialMotion(rest_energy=rest_energy))
        packing = build_packing(spec, np.random.default_rng(0))
        assert check(packing).ok, rest_energy
        fired[rest_energy] = packing.counters["rest_rule"] / len(packing.radii)
    assert fired[1e-6] > 0.1  # about a quarter of the spheres at the default
    assert 0.0 < fired[1e-9] < fired[1e-6]
    assert fired[0.0] == 0.0
