# Dyachenko & Dyachenko (2016), Fig. 4: binary mixture r1/r2 = 10 (r1 = 0.05, r2 = 0.005) with
# 24 vol% fines, K = 0 and K = 0.3 (2 cases). The paper's bulk porosity: 0.25 at K = 0, 0.38 at
# K = 0.3. About 270,000 (K = 0) and 190,000 (K = 0.3) spheres per packing, 2-4 s each.
# Measured with 12 replicas (the sweep's steady window): 0.2476 +/- 0.0009 in z = [0.3, 0.5] at
# K = 0, 0.3957 +/- 0.0043 in z = [0.3, 0.6] at K = 0.3; the fines' solid fraction is 0.35 in
# the lowest 0.05, 0.17 from 0.05 to 0.55, under 0.01 above 0.8 (plot --height --by-class).
name: fig4
base_seed: 2016
replicas: 200
sizes: {radii: [0.05, 0.005], fractions: [0.76, 0.24]}
adhesion: {K: [0.0, 0.3], K_wall: 0.0}
analysis: {dx: 0.0005, kind: plane, fold: true}
