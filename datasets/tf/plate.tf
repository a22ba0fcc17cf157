# plate-64 (tests/mpi/make_volume.py --scene plate): a one-voxel-thin opaque
# plate (255) off the even lattice, a thin plate (200), a soft ball (120).
# value  r     g     b     a (per voxel spacing)
0    0    0    0    0
60   0    0    0    0
120  0.3  0.6  0.9  0.05
180  0.9  0.5  0.3  0.3
255  1.0  0.9  0.6  0.9
