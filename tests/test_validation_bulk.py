"""Bulk structure of sequential deposition against published figures (issue 2).

Sources: Visscher & Bolsterli, Nature 239 (1972) 504 (K = 0: packing fraction about 0.58);
Dyachenko & Dyachenko, Theor. Found. Chem. Eng. 50 (2016) (bulk porosity 0.42 at K = 0; looser
beds at higher K); Jullien & Meakin, Europhys. Lett. 4 (1987) 1385 and Lubachevsky, Privman &
Roy, arXiv cond-mat/9207014 (ballistic deposition, K = 1: about 0.146-0.15, contact number 2).
"""

import math

import numpy as np
import pytest
from engine_helpers import core_packing_fraction, make_packing

from packbed.packing import ON_BOTTOM
from packbed.profiles import Window, bulk_porosity, contact_pairs, packing_arrays


def _core(packing, diameters=3):
    """Packing fraction at least `diameters` diameters from walls, floor and bed top."""
    d = 2 * packing.radii.max()
    top = float(np.max(packing.centers[:, 2] + packing.radii))
    return core_packing_fraction(packing, diameters * d, diameters * d, top - diameters * d)


def test_k0_monodisperse_bulk_is_visscher_bolsterli(mono_k0):
    fractions = [_core(mono_k0)] + [_core(make_packing((0.02,), (1.0,), seed=s)) for s in (1, 2)]
    mean = float(np.mean(fractions))
    assert mean == pytest.approx(0.58, abs=0.015), fractions


def _mean_contact_number(packing):
    pairs = len(contact_pairs(packing.centers, packing.radii))
    floor = np.count_nonzero(packing.status == ON_BOTTOM)
    return (2 * pairs + floor) / packing.n_spheres


def test_k1_is_ballistic_deposition():
    """K = 1 sticks at first touch: a loose bed, 0.15 +/- 0.02, two contacts per sphere.

    Measured well above the floor (where the density is higher and falls off towards the bulk)
    and well below the rough top.
    """
    packing = make_packing((0.01,), (1.0,), k=1.0, seed=4)
    assert core_packing_fraction(packing, 0.06, 0.2, 0.6) == pytest.approx(0.15, abs=0.02)
    assert _mean_contact_number(packing) == pytest.approx(2.0, abs=0.1)
    # The density falls monotonically (in coarse slabs) from the floor towards the bulk value.
    slabs = [core_packing_fraction(packing, 0.06, z, z + 0.1) for z in (0.0, 0.1, 0.2)]
    assert slabs[0] > slabs[1] > slabs[2] - 0.005


def test_bulk_porosity_increases_with_k():
    """The paper's Fig. 3 trend: higher adhesion, looser bed (averaged over seeds)."""
    ks = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    porosity = []
    for k in ks:
        fractions = [
            core_packing_fraction(make_packing((0.02,), (1.0,), k=k, seed=s), 0.12, 0.12, 0.6)
            for s in (21, 22)
        ]
        porosity.append(1.0 - float(np.mean(fractions)))
    assert all(np.diff(porosity) > 0), dict(zip(ks, porosity, strict=True))


# Fig. 4 beds measured by the sweep (jobs/fig4.yaml with 12 packings per case, seeds
# [2016, case, 0..11]): the steady window, the bulk porosity +/- SE, and the spread of one packing
# (SE x sqrt(12)). K = 0: z = [0.3, 0.5], 0.2476 +/- 0.0009; K = 0.3: z = [0.3, 0.6],
# 0.3957 +/- 0.0043 (3.6 SE looser than the paper's 0.38).
FIG4 = {0.0: ((0.3, 0.5), 0.0009 * math.sqrt(12)), 0.3: ((0.3, 0.6), 0.0043 * math.sqrt(12))}


@pytest.mark.parametrize(("k", "paper"), [(0.0, 0.25), (0.3, 0.38)])
def test_binary_bulk_porosity_of_fig_4(k, paper):
    """Binary r1/r2 = 10 (r1 = 0.05), 24 vol % fines: the paper's bulk porosity 0.25 at K = 0
    and 0.38 at K = 0.3 (Fig. 4). Two packings in the steady window the sweep finds for these
    beds, held to the paper within 3 standard errors of their mean (the spread of one packing,
    measured over 12, over sqrt(2))."""
    (z0, z1), spread = FIG4[k]
    window = Window(x0=0.3, x1=0.7, y0=0.3, y1=0.7, z0=z0, z1=z1)
    values = []
    for seed in (31, 32):
        packing = make_packing((0.05, 0.005), (0.76, 0.24), k=k, seed=seed)
        values.append(bulk_porosity(*packing_arrays(packing), window=window, margin=0.3))
    assert float(np.mean(values)) == pytest.approx(paper, abs=3.0 * spread / math.sqrt(2)), values
