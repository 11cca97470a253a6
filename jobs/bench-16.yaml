# Scaling benchmark of the sweep: 16 equal packings (monodisperse r = 0.01 in the unit cube,
# about 140,000 spheres each). Compare the wall time on 1 and 2 ranks:
#   python -m packbed.sweep jobs/bench-16.yaml -o /tmp/b1.h5 --overwrite
#   mpiexec -n 2 python -m packbed.sweep jobs/bench-16.yaml -o /tmp/b2.h5 --overwrite
# The summary lists each rank's busy and idle time.
name: bench-16
replicas: 16
sizes: {radii: [0.01]}
adhesion: {K: 0.0}
