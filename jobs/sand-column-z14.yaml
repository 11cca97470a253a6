# issue 10's table: sand 0.8 mm in a 20 mm square column, L = 1 mm, a hand-chosen interior window
replicas: 100
box: {lx: 20, ly: 20, height: 20}
sizes: {radii: [0.4]}
adhesion: {K: [0.3, 0]}
analysis: {n_points: 1001, window: {z: [2.4, 14]}}
