# Scaling benchmark of the sweep on the paper's Fig. 4 bed: 16 equal packings (binary
# r1/r2 = 10, 24 vol% fines, K = 0; about 270,000 spheres, 3.5 s each with check and analysis).
# Compare the wall time on 1 and 2 ranks:
#   python -m packbed.sweep jobs/bench-16-binary.yaml -o /tmp/c1.h5 --overwrite
#   mpiexec -n 2 python -m packbed.sweep jobs/bench-16-binary.yaml -o /tmp/c2.h5 --overwrite
name: bench-16-binary
replicas: 16
sizes: {radii: [0.05, 0.005], fractions: [0.76, 0.24]}
adhesion: {K: 0.0}
