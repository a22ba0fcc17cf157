# marschner-lobb (uint8, signal 0..1 scaled to 0..255): a thin shell around
# the classic isovalue 0.5 (127.5), so the ripples read as a surface, with a
# faint cool haze below it and a warm one above.
# value  r     g     b     a (per voxel spacing)
0        0.1   0.2   0.6   0
90       0.2   0.4   0.9   0.003
118      0.3   0.6   1.0   0.03
128      0.95  0.95  0.9   0.5
138      1.0   0.6   0.2   0.03
170      1.0   0.4   0.1   0.003
255      1.0   0.3   0.1   0
