"""Physical constants and the laws' domain limits, defined once (the compiled core is
told them when it is bound, ``viip.core``)."""

#: Gravitational acceleration (m/s^2), a positive magnitude; gravity acts along -z.
G = 9.81

#: Smallest COG height above the ZMP plane (m) for which the inverted pendulum of
#: Eq. (16)-(19) is defined (``viip.laws.zmp.cog_accel_ref``).
MIN_PENDULUM_HEIGHT = 1e-3

#: Smallest referential vertical force (N) the ZMP manipulation's pendulum rate is taken
#: at, ``omega = sqrt(max(ref f_z, MIN_OMEGA_FORCE) / (m (z_G - z_Z)))`` (Eq. (19)): keeps
#: omega > 0 where Eq. (7) lets ref f_z reach 0 (``viip.laws.zmp.HorizontalLaw``).
MIN_OMEGA_FORCE = 1e-9
