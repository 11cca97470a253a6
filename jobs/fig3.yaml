# Dyachenko & Dyachenko (2016), Fig. 3: the monodisperse bed of Fig. 2 at adhesion coefficients
# K = 0, 0.2, 0.6 and 1 (4 cases). Higher K: a looser bed and faster damping of the oscillation;
# K = 1 is ballistic deposition (packing fraction about 0.15).
# Measured with 200 replicas: bulk 0.4159 +/- 0.0006 (K = 0) and 0.4448 +/- 0.0010 (K = 0.2) in
# the steady window z = [0.3, 0.6]; at K = 0.6 and 1 the unit cube is too shallow for a steady
# range (the loose top reaches the floor layers): the sweep reports "no steady range" and a
# drift, and the window's porosity (0.72, 0.85) is not a bulk value. Use a taller container.
name: fig3
base_seed: 2016
replicas: 2000
sizes: {radii: [0.05], fractions: [1.0]}
adhesion: {K: [0.0, 0.2, 0.6, 1.0], K_wall: 0.0}
analysis: {dx: 0.001, kind: plane, fold: true}
