# MNI152 T1 template (skull-stripped, uint8): grey matter a veil, white matter dense
0      0     0     0     0
60     0     0     0     0
120    0.9   0.6   0.5   0.01
170    0.9   0.65  0.55  0.02
205    1.0   0.9   0.8   0.15
235    1.0   0.97  0.92  0.4
255    1.0   0.97  0.92  0.4
