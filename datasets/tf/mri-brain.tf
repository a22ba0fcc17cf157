# mri-brain (Colin27 T1, uint8 after the 0.5-99.5 % window): air and CSF
# below ~40 clear; skin and grey matter (~60-130) a faint warm veil; white
# matter (~140-190) bright and denser, so the gyri show through the scalp;
# scalp fat (>195) hidden again so it does not wall the brain in.
# value  r     g     b     a (per voxel spacing)
0        0     0     0     0
40       0     0     0     0
70       0.9   0.6   0.5   0.004
120      0.9   0.65  0.55  0.006
140      1.0   0.9   0.8   0.1
170      1.0   0.97  0.92  0.35
195      1.0   0.9   0.7   0
255      1.0   0.9   0.7   0
