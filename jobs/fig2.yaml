# Dyachenko & Dyachenko (2016), Fig. 2: monodisperse spheres of radius 0.05 in the unit cube,
# no adhesion between spheres or with the walls. The paper: porosity 1 at the wall, first minimum
# 0.38 at 1.5 radii, maximum 0.55 at 2 radii, damped within about 5 radii, bulk 0.42.
# About 900 spheres per packing (10 ms): 2000 packings take well under a minute on 2 cores.
name: fig2
base_seed: 2016
replicas: 2000
box: {lx: 1.0, ly: 1.0, height: 1.0}
sizes: {radii: [0.05], fractions: [1.0]}
adhesion: {K: 0.0, K_wall: 0.0}
analysis: {dx: 0.001, kind: plane, fold: true}
