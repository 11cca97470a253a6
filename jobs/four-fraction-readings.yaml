# The paper's four-fraction bed (jobs/four-fraction.yaml: r1/r2 = 10, r1/r3 = 20, r1/r4 = 30, equal
# volume fractions) under several readings, in a reduced box 0.8 x 0.8 x 1 (8 x 8 x 10 sand
# diameters, about 64 % of the unit cube's 7.6 million spheres). Well mixed: K = 0.3 on every
# sphere pair (eq. 3 as written), K = 0.3 between sand spheres only (adhesion.classes: [0]; the
# fines never stick), and K = 0 (no adhesion, the densest the deposition gives). The filtration
# reading of the paper's text ("a porous bed of sand particles and a polydisperse ensemble of
# admixture particles is formed during the purification of water [...] on a sand bed"): a sand
# bed first, then the three admixture fractions fed onto it (sizes.stages: [0, 1, 1, 1]), each
# stage until 1000 spheres in a row would stick out above the top (the admixture overflows at
# once where it lands on a top sand sphere), with K on all pairs and on sand only. The window is
# fixed, z = 0.3 to 0.6 (3 sand diameters above the floor and 4 below the top): with a few
# packings the steady-range test has too little to go on.
name: four-fraction-readings
base_seed: 2016
replicas: 2
sizes:
  radii: [0.05, 0.005, 0.0025, 0.0016666666666666668]  # 0.05 / 30 for the finest
  fractions: [0.25, 0.25, 0.25, 0.25]
box: {lx: 0.8, ly: 0.8, height: 1.0}
adhesion: {K_wall: 0.0}
analysis: {dx: 0.0005, kind: plane, fold: true, window: {z: [0.3, 0.6]}}
cases:
  - {name: K=0.3 all pairs, adhesion: {K: 0.3}}
  - {name: K=0.3 sand only, adhesion: {K: 0.3, classes: [0]}}
  - {name: K=0, adhesion: {K: 0.0}}
  - name: "filtration: sand, then the fines, K=0.3 all pairs"
    adhesion: {K: 0.3}
    sizes: {stages: [0, 1, 1, 1]}
    stopping: {max_overflows: 1000}
  - name: "filtration: sand, then the fines, K=0.3 sand only"
    adhesion: {K: 0.3, classes: [0]}
    sizes: {stages: [0, 1, 1, 1]}
    stopping: {max_overflows: 1000}
