"""Sections of spheres by the planes x = const, split into horizontal bands (packbed.steady).

One pass over the spheres adds each section's area, clipped to the y range and to each band it
reaches, to its (band, plane) cell. A disc whose y extent lies inside the y range is clipped by
the band's z edges only: the area between two chords, 2 (S(hi) - S(lo)) with S the half-chord
integral, two arcsines. Only the discs cut by a y edge take the general disc-rectangle area. This
is what makes the x profile of every band cost about as much as the profile of one window: cut
into bands one diameter high, nearly every disc is cut by a band edge.
"""

from math import sqrt

from packbed.kernels.jit import kernel
from packbed.kernels.sections import _half_chord_integral, disc_rect_area


@kernel
def _search(a, v, right):
    """np.searchsorted(a, v, side="right" if right else "left") for ascending a, started from
    the guess of evenly spaced a (exact for any ascending a; a step or two when even)."""
    n = a.size
    span = a[n - 1] - a[0]
    g = 0
    if span > 0.0:
        g = min(max(int((v - a[0]) / span * (n - 1)), 0), n)
    if right:
        while g > 0 and a[g - 1] > v:
            g -= 1
        while g < n and a[g] <= v:
            g += 1
    else:
        while g > 0 and a[g - 1] >= v:
            g -= 1
        while g < n and a[g] < v:
            g += 1
    return g


@kernel
def band_plane_areas(x, y, z, r, positions, y0, y1, edges, out):
    """Add to out[k, p] the solid area of the plane x = positions[p] inside [y0, y1] x
    [edges[k], edges[k + 1]], over the spheres (x, y, z, r). positions and edges ascending;
    spheres are summed in index order."""
    n_bands = edges.size - 1
    for i in range(r.size):
        ri = r[i]
        if y[i] + ri <= y0 or y[i] - ri >= y1:
            continue
        p0 = _search(positions, x[i] - ri, False)
        p1 = _search(positions, x[i] + ri, True)
        k0 = max(_search(edges, z[i] - ri, True) - 1, 0)
        k1 = min(_search(edges, z[i] + ri, False), n_bands)
        for p in range(p0, p1):
            d = positions[p] - x[i]
            rho2 = ri * ri - d * d
            if rho2 <= 0.0:
                continue
            rho = sqrt(rho2)
            if y[i] - rho >= y0 and y[i] + rho <= y1:
                # between two chords; each edge's half-chord integral serves both its bands
                below = _half_chord_integral(edges[k0] - z[i], rho)
                for k in range(k0, k1):
                    above = _half_chord_integral(edges[k + 1] - z[i], rho)
                    out[k, p] += 2.0 * (above - below)
                    below = above
            else:
                for k in range(k0, k1):
                    out[k, p] += disc_rect_area(y[i], z[i], rho, y0, y1, edges[k], edges[k + 1])
