"""Physical constants and the laws' domain limits, defined once (the compiled core is
told them when it is bound, ``viip.core``)."""

#: Gravitational acceleration (m/s^2), a positive magnitude; gravity acts along -z.
G = 9.81

#: Smallest COG height above the ZMP plane (m) for which the inverted pendulum of
#: Eq. (16)-(19) is defined (``viip.laws.zmp.cog_accel_ref``).
MIN_PENDULUM_HEIGHT = 1e-3
