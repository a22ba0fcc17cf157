# value r g b a
0 0 0 0 0
255 1 1 1 0.5
