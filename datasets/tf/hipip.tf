# hipip (uint8 electron density, peak 255 at the iron atoms): faint blue
# bonds and outer density, green backbone atoms, orange-red iron-sulphur
# cluster at the core.
# value  r     g     b     a (per voxel spacing)
0        0     0     0     0
20       0.1   0.2   0.8   0
40       0.2   0.4   1.0   0.04
70       0.2   0.9   0.4   0.15
110      0.4   1.0   0.3   0.3
160      1.0   0.7   0.1   0.4
255      1.0   0.2   0.1   0.5
