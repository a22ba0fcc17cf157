# electrostatic potential (kT/e): negative red, positive blue, near zero clear
-100   0.8   0.1   0.1   0.5
-10    0.9   0.2   0.2   0.08
-4     0.9   0.3   0.3   0
4      0.3   0.3   0.9   0
10     0.2   0.2   0.9   0.08
100    0.1   0.1   0.8   0.5
