# Example ivr transfer function (docs/design.md: Transfer functions).
#
# One control point per line:   value  r  g  b  a
#   value  a data value in the volume's own units (not stretched: this file
#          is written for 8-bit data, 0..255); values must not decrease
#   r g b  colour in [0, 1]
#   a      opacity of one sample taken at the opacity unit distance
#          (--opacity-unit, default the smallest voxel spacing), in [0, 1];
#          keep it moderate, it accumulates over many samples along a ray
# Colour and opacity are linear between points and constant outside them.
# Two points with the same value make a step (the later one wins at it).
# '#' starts a comment anywhere on a line; blank lines are ignored.

# value   r     g     b     a
  0       0.00  0.00  0.00  0.00   # background: transparent
  30      0.00  0.00  0.00  0.00   # noise floor
  60      0.85  0.55  0.45  0.03   # faint skin-coloured soft tissue
  90      0.90  0.62  0.52  0.02

  120     0.92  0.86  0.72  0.20   # bone starts
  200     1.00  0.97  0.90  0.55   # dense bone: nearly opaque ivory
  255     1.00  1.00  0.96  0.60
