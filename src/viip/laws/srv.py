"""The strict referential velocity (SRV) of the COG: the right-hand side of Eq. (20).

Section 2.3 of Sugihara & Nakamura: the referential COG acceleration of Eq. (16)-(18)
is integrated into the SRV, which the whole-body resolution meets through the COG
Jacobian, ``J_G ref theta' = ref p_G'`` (Eq. (20)).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from .checks import positive

_ndarray = np.ndarray


# -- strict referential velocity, input of Eq. (20) ----------------------------------------
class SrvIntegrator:
    """Integrates the referential COG acceleration into the strict referential velocity.

    The SRV ``ref p_G'`` (m/s) is the right-hand side of Eq. (20),
    ``J_G ref theta' = ref p_G'``. Two sources of the velocity being integrated:

    ``mode="reference"``
        ``ref p' <- ref p' + ref p'' dt``: integrates its own previous output, re-seeded by
        :meth:`reset` (e.g. with the measured COG velocity at touchdown or when Eq. (20)
        is re-activated after a flight, where it is invalid). Smooth and free of sensor
        noise, and exact when the joints track the reference; but it is open loop in
        velocity: whatever the robot fails to realise (servo lag, slip, model error)
        accumulates as drift between the reference and the true COG velocity (the paper's
        stepping test needed an extra PID loop to remove such integral drift).
    ``mode="measured"``
        ``ref p' = p'_measured + ref p'' dt``: a one-tick increment on the measured COG
        velocity. No drift, the reference is re-anchored to the robot every tick; but
        measurement noise (differentiated encoders, base estimate) passes straight into
        the joint velocity references, and the increment ``ref p'' dt`` is small compared
        with that noise, so the realised acceleration depends on the servo stiffness.

    ``mode="blend"`` (what viip's schemes use; the class default is ``"reference"``)
        ``ref p' <- ref p' + ref p'' dt + (p'_measured - ref p') dt / tau``: the reference
        integrator, pulled toward the measured velocity with time constant ``tau``. It is
        as smooth as "reference" in steady state (noise is low-passed by ``tau``), but a
        velocity the robot actually has (a push, a landing) is accepted within ``tau``
        instead of being fought by stiff joints, which otherwise tip the whole robot over a
        sole edge as a rigid body.

    Parameters
    ----------
    dt : float
        Control period (s), > 0.
    mode : {"reference", "measured", "blend"}
    v0 : sequence of 3 floats
        Initial referential velocity (m/s) for ``mode="reference"``.
    tau : float
        Time constant (s) of the pull toward the measured velocity in ``mode="blend"``.
    """

    __slots__ = ("dt", "mode", "_measured", "v", "_alpha")

    MODES = ("reference", "measured", "blend")

    def __init__(self, dt: float, mode: str = "reference", v0=(0.0, 0.0, 0.0), tau: float = 0.02):
        self.dt = positive("control period dt", dt, "s")
        if mode not in self.MODES:
            raise ParameterError(f"SRV source mode: got {mode!r}; must be one of {self.MODES}")
        tau = positive("SRV blend time constant tau", tau, "s")
        self.mode = mode
        self._measured = mode == "measured"
        self._alpha = min(1.0, self.dt / tau) if mode == "blend" else 0.0
        #: current strict referential velocity (m/s), updated in place by step()
        self.v = np.zeros(3)
        self.reset(v0)

    def reset(self, v) -> None:
        """Re-seed the referential velocity (m/s, 3 floats)."""
        for i in range(3):
            x = float(v[i])
            if not math.isfinite(x):
                raise ParameterError(f"velocity v[{i}]: got {x!r} m/s; must be finite")
            self.v[i] = x

    def twin_buffers(self) -> dict:
        """What a compiled twin of :meth:`step` is told (``Core.bind_contact``): the state
        ``v`` (written in place by either), the period, the blend factor ``dt / tau`` (0
        outside ``mode="blend"``) and whether the source is the measured velocity."""
        return {"srv_v": self.v, "srv_dt": self.dt, "srv_alpha": self._alpha, "srv_measured": self._measured}

    def step(self, accel_ref, v_measured=None, out: np.ndarray | None = None) -> np.ndarray:
        """Advance one period with ``ref p_G''`` (m/s^2, 3 floats); return ``ref p_G'``.

        ``v_measured`` (m/s, 3 floats) is required in ``mode="measured"`` and ignored
        otherwise. The result is written into ``out`` if given, else a new (3,) array; the
        internal state ``self.v`` is updated in place.
        """
        dt = self.dt
        a0, a1, a2 = accel_ref.tolist() if type(accel_ref) is _ndarray else (accel_ref[0], accel_ref[1], accel_ref[2])
        if self._measured or self._alpha > 0.0:
            if v_measured is None:
                raise ParameterError(f"measured velocity v_measured: got None; required in mode='{self.mode}'")
            m0, m1, m2 = (v_measured.tolist() if type(v_measured) is _ndarray
                          else (v_measured[0], v_measured[1], v_measured[2]))
        if self._measured:
            v0, v1, v2 = m0 + a0 * dt, m1 + a1 * dt, m2 + a2 * dt
        else:
            v0, v1, v2 = self.v.tolist()
            v0 += a0 * dt
            v1 += a1 * dt
            v2 += a2 * dt
            a = self._alpha
            if a > 0.0:
                v0 += a * (m0 - v0)
                v1 += a * (m1 - v1)
                v2 += a * (m2 - v2)
        v = self.v
        v[:] = (v0, v1, v2)
        if out is None:
            return v.copy()
        out[:] = v
        return out
