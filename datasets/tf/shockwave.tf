# shockwave (uint8): the rippled wake inside the front stays below ~120,
# the thin shock shell peaks at 255. Wake as translucent blue layers, the
# front a faint orange-white sheet that brightens where it is seen edge-on.
# value  r     g     b     a (per voxel spacing)
0        0     0     0     0
15       0.1   0.2   0.6   0
40       0.2   0.4   0.9   0.03
90       0.3   0.7   1.0   0.08
130      0.9   0.6   0.3   0.03
200      1.0   0.7   0.2   0.04
255      1.0   0.95  0.8   0.08
