# electron density (sigma units): below 1 clear, the 1.5 sigma contour and up yellow-white
0      0     0     0     0
1.0    0.9   0.7   0.2   0
1.5    0.95  0.8   0.3   0.3
3.0    1.0   1.0   0.8   0.6
