"""Physical constants shared by the radars and the vehicle (one home each, SI units)."""

from __future__ import annotations

#: Speed of light in vacuum, m/s (exact, SI).
C_MPS = 299_792_458.0
#: Boltzmann constant, J/K (exact, SI).
BOLTZMANN_J_PER_K = 1.380649e-23
#: Standard noise temperature T0, K.
T0_K = 290.0
#: k T0, the thermal noise density at 290 K, W/Hz.
BOLTZMANN_T0_W_PER_HZ = BOLTZMANN_J_PER_K * T0_K
#: Gravity for the vehicle model, friction limits and the 0.25 g false-activation
#: criterion, m/s^2: standard gravity (9.80665) to the 9.81 the vehicle models,
#: scores and published AEB figures use.
G_MPS2 = 9.81
