"""Constants shared by every layer."""

#: Gravitational acceleration (m/s²), along −z of the world.
GRAVITY = 9.81

#: The control period (s): sensors, estimator, compensator and hand commands
#: all run at 1 kHz, the paper's servo rate.
CONTROL_PERIOD_S = 1e-3
