# head CT in Hounsfield units: air clear, skin a faint veil, bone opaque ivory
-1024  0     0     0     0
-300   0     0     0     0
-100   0.85  0.55  0.45  0.01
60     0.85  0.55  0.45  0.01
200    0.9   0.6   0.5   0
300    0.95  0.85  0.7   0
700    1.0   0.95  0.85  0.4
2000   1.0   1.0   0.95  0.8
