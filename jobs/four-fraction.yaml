# Dyachenko & Dyachenko (2016), four fractions: r1 = 0.05 and r1/r2 = 10, r1/r3 = 20,
# r1/r4 = 30, equal volume fractions, K = 0.3. The paper: porosity falls from 1 at the wall to
# 0.23 with hardly any oscillation (packbed gives 0.42, see docs/performance.md). About 7.6
# million spheres per packing: 100 s each with check and analysis on one core of the project's
# machine, 2.2 GB of memory per rank (run on a cluster: jobs/sweep.sbatch).
name: four-fraction
base_seed: 2016
replicas: 16
sizes:
  radii: [0.05, 0.005, 0.0025, 0.0016666666666666668]  # 0.05 / 30 for the finest
  fractions: [0.25, 0.25, 0.25, 0.25]
adhesion: {K: 0.3, K_wall: 0.0}
analysis: {dx: 0.0005, kind: plane, fold: true}
