# skull (CT-like phantom, uint8): air 0, soft tissue ~77, brain 84-110,
# bone 255. Skin a faint veil, brain hidden, bone opaque ivory.
# value  r     g     b     a (per voxel spacing)
0        0     0     0     0
50       0     0     0     0
70       0.85  0.55  0.45  0.015
85       0.85  0.55  0.45  0.015
100      0.9   0.5   0.45  0
170      0.95  0.85  0.7   0
215      1.0   0.95  0.85  0.3
255      1.0   1.0   0.95  0.5
