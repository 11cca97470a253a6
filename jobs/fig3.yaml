# Dyachenko & Dyachenko (2016), Fig. 3: the monodisperse bed of Fig. 2 at adhesion coefficients
# K = 0, 0.2, 0.6 and 1 (4 cases). Higher K: a looser bed and faster damping of the oscillation;
# K = 1 is ballistic deposition (packing fraction about 0.15).
name: fig3
base_seed: 2016
replicas: 2000
sizes: {radii: [0.05], fractions: [1.0]}
adhesion: {K: [0.0, 0.2, 0.6, 1.0], K_wall: 0.0}
analysis: {dx: 0.001, kind: plane, fold: true}
