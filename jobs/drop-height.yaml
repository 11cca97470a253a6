# Bulk porosity against the drop height (issue 13, dry beds): the Fig. 2 bed (monodisperse
# r = 0.05, d = 0.1, in the unit cube, K = 0 on spheres and walls) under the inertial model,
# each sphere released at rest h above the highest sphere under it (inertial.release: above_bed,
# h/d = 0 to 5), beside the paper's release at the top of the container (the drop height then
# shrinks from about 9 d to nearly 0 as the bed rises) and the quasi-static model (the limit of
# no speed at all). Measured as docs/validation.md measures Fig. 2 (planes, folded, the steady
# window 3 d clear of the side walls). About 750-970 spheres a packing, 0.25-0.4 s each under the
# inertial model (an outside run: means 0.24-0.40 s, at most 0.57 s): python
# scripts/drop_height.py runs it (4-5 minutes on 2 ranks of the AMD EPYC here).
name: drop-height
on_failure: record
base_seed: 2016
replicas: 200
box: {lx: 1.0, ly: 1.0, height: 1.0}
sizes: {radii: [0.05], fractions: [1.0]}
adhesion: {K: 0.0, K_wall: 0.0}
analysis: {dx: 0.001, kind: plane, fold: true}
cases:
  - {name: quasistatic, motion: quasistatic}
  - {name: h/d=0, motion: inertial, inertial: {release: above_bed, release_height: 0.0}}
  - {name: h/d=0.25, motion: inertial, inertial: {release: above_bed, release_height: 0.025}}
  - {name: h/d=0.5, motion: inertial, inertial: {release: above_bed, release_height: 0.05}}
  - {name: h/d=1, motion: inertial, inertial: {release: above_bed, release_height: 0.1}}
  - {name: h/d=2, motion: inertial, inertial: {release: above_bed, release_height: 0.2}}
  - {name: h/d=5, motion: inertial, inertial: {release: above_bed, release_height: 0.5}}
  - {name: top, motion: inertial, inertial: {release: top}}
