# Beyond the paper: the monodisperse bed of Fig. 2 and Fig. 3 (r = 0.05, base 1 x 1) at K = 0 to
# 1 in steps of 0.1, in a container 4 high (40 diameters): the unit cube is too shallow for a
# steady bulk at K >= 0.6 (the floor layers and the loose top meet; jobs/fig3.yaml). At height 4
# the sweep finds a steady window for every K (scripts/reproduce_paper.py reports each case's
# window and the height a steady state needs, from the height profile of the core porosity).
# About 1,000 (K = 1) to 4,000 (K = 0) spheres per packing.
name: k-sweep
base_seed: 2016
replicas: 200
sizes: {radii: [0.05], fractions: [1.0]}
box: {lx: 1.0, ly: 1.0, height: 4.0}
adhesion: {K: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0], K_wall: 0.0}
analysis: {dx: 0.001, kind: plane, fold: true}
