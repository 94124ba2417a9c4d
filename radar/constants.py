"""Physical constants, each with one home (SI units)."""

#: Speed of light in vacuum, m/s.
C_MPS = 299_792_458.0
#: Standard gravity, m/s^2.
G_MPS2 = 9.80665
