# Mean porosity of a bed in a cylindrical tube against the tube-to-sphere diameter ratio D/d
# (issue 14): monodisperse spheres, K = 0, D/d = 2.01, 3, 5, 10, 20 and 50. Lengths in sphere
# diameters (r = 0.5, so d = 1 L and box.tube.diameter is D/d itself). Every tube is 24 d high
# and measured in the window z = 4 to 18 d (4 d clear of the floor layers, about 5 d below the
# loose top), over its whole cross-section: window_porosity (wall layers in), and the radial
# profile porosity_radial against the distance from the wall every 0.02 d, with their means
# and standard errors. Spheres per packing: about 65 (D/d = 2.01) to 46,000 (D/d = 50); the narrow
# tubes get more packings (their window holds few spheres, so each packing scatters more).
# D/d = 2 exactly is left out: there the engine stalls (every one of the first 4 seeds: "did not
# come to rest within 10000 events" at sphere 27 to 43, 5-26 s each); D/d = 2.01 builds (65
# spheres a packing, 0.01 s). One packing of D/d = 50: 45,882 spheres in 1.4 s on this machine.
# Dry run first: python -m packbed.sweep jobs/tube-dd.yaml --dry-run (here: about 1.5 minutes of
# compute in all, 5,532 packings).
# Under on_failure: record a packing the engine cannot finish is kept out of every mean and listed
# in the case's failures/ group (scripts/tube_validation.py reports how many): known, about 1
# packing in 2000 of D/d = 2.01 (replica 1927: a sphere in the narrow column did not come to
# rest, the near-degenerate column of wip/README.md).
name: tube-dd
on_failure: record
base_seed: 2016
sizes: {radii: [0.5], fractions: [1.0]}
adhesion: {K: 0.0, K_wall: 0.0}
analysis: {radial: {spacing: 0.02, kind: surface, z: [4.0, 18.0]}}
cases:
  - {name: D/d=2.01, box: {tube: {diameter: 2.01, height: 24.0}}, replicas: 2000}
  - {name: D/d=3, box: {tube: {diameter: 3.0, height: 24.0}}, replicas: 2000}
  - {name: D/d=5, box: {tube: {diameter: 5.0, height: 24.0}}, replicas: 1000}
  - {name: D/d=10, box: {tube: {diameter: 10.0, height: 24.0}}, replicas: 400}
  - {name: D/d=20, box: {tube: {diameter: 20.0, height: 24.0}}, replicas: 100}
  - {name: D/d=50, box: {tube: {diameter: 50.0, height: 24.0}}, replicas: 32}
