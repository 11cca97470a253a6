# A square box and a tube of the same cross-section give the same bulk porosity (issue 14):
# monodisperse spheres, K = 0, quasi-static, lengths in sphere diameters (r = 0.5, d = 1 L).
# The box is L = 20 d square; the tube's cross-section has the same area, D = 2 L / sqrt(pi)
# = 22.5676 d. Both are 24 d high and measured in the same window z = 4 to 18 d (4 d clear of the
# floor layers, about 5 d below the loose top, as jobs/tube-dd.yaml). Bulk = the porosity of the
# window's core 4 d clear of the side walls, measured the same way in both, by quadrature of
# exact section porosities at 0.02 d: the box's x profile (planes x = const over the window's
# y range, here [4, 16] d) averaged over x in [4, 16] d (the square core, 144 d^2), the tube's
# radial profile (coaxial cylinders) weighted by the radius over 4 d from the wall to the axis
# (the disc of radius D/2 - 4 d = 7.28 d, 167 d^2). Also the registry's 3 d cores: the tube's
# core_porosity, the box's bulk_porosity (x in [3, 17] d; y in [4, 16] d, the window's y range).
# About 10,600 spheres per packing, 0.1-0.3 s each. scripts/tube_validation.py reads the
# results (box-vs-tube.h5) and writes the comparison.
name: box-vs-tube
base_seed: 2016
sizes: {radii: [0.5], fractions: [1.0]}
adhesion: {K: 0.0, K_wall: 0.0}
replicas: 200
cases:
  - name: box L=20d
    box: {lx: 20.0, ly: 20.0, height: 24.0}
    analysis: {dx: 0.02, kind: plane, fold: true, window: {y: [4.0, 16.0], z: [4.0, 18.0]}}
  - name: tube D=22.57d
    box: {tube: {diameter: 22.567583341910254, height: 24.0}}
    analysis: {radial: {spacing: 0.02, kind: surface, z: [4.0, 18.0]}}
