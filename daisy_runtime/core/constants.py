"""Physical constants, one copy each."""

GRAVITY_MPS2 = 9.81  # standard gravity as the control path uses it, m/s^2
