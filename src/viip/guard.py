"""The checks of a Measurement at the controller's interface (docs/controller-interface.md).

One definition of the rules (:class:`MeasurementRules`); two checkers of them on the
same numbers: :meth:`MeasurementGuard.check` in Python (the Python tick path, and the
message of every refusal on either path), and the compiled core's ``Core.update``, which
reads every value of the measurement anyway and is told the rules at bind time
(:meth:`MeasurementGuard.bounds`). tests/test_guard.py holds the two equal over a matrix
of bad measurements.

A measurement is refused when

- a field is missing, is not numbers, or has the wrong shape;
- a value is NaN or inf (a broken force/torque reading is never "no contact");
- a value is out of its physical range: a joint more than ``joint_margin`` outside its
  limits, a base farther than ``max_base_distance`` from the world origin, a rate or a
  wrench beyond the bounds below;
- the base quaternion is not a unit quaternion within ``quat_tol``;
- its time does not increase (the first tick after ``reset`` may repeat the reset
  sample's time) or comes more than the watchdog period after the last good sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import MeasurementError


@dataclass(frozen=True)
class MeasurementRules:
    """The bounds a measurement must respect (SI units)."""

    #: a joint angle may read this far outside the model's limits (encoder offsets, the
    #: simulator's soft limits), rad
    joint_margin: float = 0.1
    #: the watchdog: a sample more than this many control periods after the last good one
    #: is stale
    watchdog_periods: int = 10
    #: | |base_quat| - 1 | at most this
    quat_tol: float = 0.01
    #: |base_pos| per axis, m
    max_base_distance: float = 1e3
    #: |base_linvel| per axis, m/s
    max_speed: float = 100.0
    #: |v_joints|, |base_angvel| per entry, rad/s
    max_rate: float = 1e3
    #: |ankle_wrench| per entry, in body weights (N, and N m per metre)
    max_wrench_bw: float = 100.0


RULES = MeasurementRules()

#: the fields of a Measurement, in the order they are checked: (name, unit)
FIELDS = (("t", "s"), ("base_pos", "m"), ("base_quat", ""), ("q_joints", "rad"), ("v_joints", "rad/s"),
          ("base_linvel", "m/s"), ("base_angvel", "rad/s"), ("ankle_wrench", "N, N m"))
_WRENCH = ("f_x", "f_y", "f_z", "m_x", "m_y", "m_z")


class MeasurementGuard:
    """The rules for one robot and control period, and the clock of the last good sample.

    ``clock`` is ``[time of the last good sample (NaN: none since reset), 1 if the next
    sample may repeat that time (the first tick after reset), else 0]``; the compiled core
    reads and writes the same array.
    """

    def __init__(self, robot, dt: float, rules: MeasurementRules = RULES, watchdog: float | None = None):
        self.robot = robot
        self.rules = rules
        n = robot.n_joints
        self.q_lo = np.asarray(robot.lower, dtype=float) - rules.joint_margin
        self.q_hi = np.asarray(robot.upper, dtype=float) + rules.joint_margin
        self.watchdog = float(rules.watchdog_periods * dt if watchdog is None else watchdog)
        self.max_wrench = rules.max_wrench_bw * robot.mass * robot.gravity
        self.clock = np.array([math.nan, 1.0])
        self._shapes = {"base_pos": (3,), "base_quat": (4,), "q_joints": (n,), "v_joints": (n,),
                        "base_linvel": (3,), "base_angvel": (3,), "ankle_wrench": (2, 6)}
        self._bound = {"base_pos": rules.max_base_distance, "v_joints": rules.max_rate,
                       "base_linvel": rules.max_speed, "base_angvel": rules.max_rate,
                       "ankle_wrench": self.max_wrench}

    def bounds(self) -> dict:
        """What the compiled core is told (``Core.bind_guard``)."""
        r = self.rules
        return {"q_lo": self.q_lo, "q_hi": self.q_hi, "clock": self.clock, "watchdog": self.watchdog,
                "max_base_distance": r.max_base_distance, "max_speed": r.max_speed, "max_rate": r.max_rate,
                "max_wrench": self.max_wrench, "quat_tol": r.quat_tol}

    def restart(self) -> None:
        """After a reset: no last sample; any finite time is accepted next."""
        self.clock[:] = (math.nan, 1.0)

    # -- the check ------------------------------------------------------------------------------
    def check(self, m, commit: bool = True) -> None:
        """Raise :class:`MeasurementError` naming the first field of ``m`` that breaks a rule;
        with ``commit``, a good sample becomes the last good one."""
        t = self._time(m)
        arrays = {name: self._array(m, name) for name, _ in FIELDS[1:]}
        for name, a in arrays.items():
            self._values(name, a)
        if commit:
            self.clock[:] = (t, 1.0 if math.isnan(self.clock[0]) else 0.0)

    def _time(self, m) -> float:
        raw = _get(m, "t")
        try:
            if isinstance(raw, (str, bytes)):
                raise TypeError
            t = float(raw)
        except (TypeError, ValueError):
            raise MeasurementError(f"measurement t: got {_show(raw)}; must be a finite number of seconds",
                                   "t") from None
        if not math.isfinite(t):
            raise MeasurementError(f"measurement t: got {t} s; must be finite", "t")
        last, may_repeat = self.clock.tolist()
        if math.isnan(last):
            return t
        if not (t > last or (may_repeat and t == last)):
            what = "stuck at" if t == last else "before"
            raise MeasurementError(f"measurement t: got {t:.9g} s, {what} the last good sample's {last:.9g} s; "
                                   "time must increase from sample to sample", "t")
        if not t - last <= self.watchdog:
            raise MeasurementError(f"measurement t: got {t:.9g} s, {t - last:.3g} s after the last good sample "
                                   f"({last:.9g} s); the watchdog allows {self.watchdog:.3g} s "
                                   f"({self.rules.watchdog_periods} control periods): the sample is stale", "t")
        return t

    def _array(self, m, name) -> np.ndarray:
        raw = _get(m, name)
        shape = self._shapes[name]
        try:
            if isinstance(raw, (str, bytes)):
                raise TypeError
            a = np.asarray(raw, dtype=float)
        except (TypeError, ValueError):
            raise MeasurementError(f"measurement {name}: got {_show(raw)}; must be a {_shape(shape)} array of "
                                   "numbers", name) from None
        if a.shape != shape:
            raise MeasurementError(f"measurement {name}: got shape {_shape(a.shape)}; must be {_shape(shape)}", name)
        return a

    def _values(self, name, a) -> None:
        unit = dict(FIELDS)[name]
        bad = ~np.isfinite(a)
        if bad.any():
            i = _first(bad)
            extra = " (a broken sensor is not 'no contact')" if name == "ankle_wrench" else ""
            raise MeasurementError(f"measurement {self._entry(name, i)}: got {a[i]}{_unit(name, i, unit)}; "
                                   f"must be finite{extra}", name)
        if name == "q_joints":
            out = (a < self.q_lo) | (a > self.q_hi)
            if out.any():
                i = _first(out)
                k = i[0]
                raise MeasurementError(
                    f"measurement {self._entry(name, i)}: got {a[k]:.6g} rad; must be within "
                    f"[{self.q_lo[k]:.6g}, {self.q_hi[k]:.6g}] rad (the joint's limits "
                    f"± {self.rules.joint_margin:g} rad)", name)
            return
        if name == "base_quat":
            norm = float(np.sqrt(np.dot(a, a)))
            if not abs(norm - 1.0) <= self.rules.quat_tol:
                raise MeasurementError(f"measurement base_quat: got {a.tolist()} (norm {norm:.6g}); must be a unit "
                                       f"quaternion x y z w, norm within {self.rules.quat_tol:g} of 1", name)
            return
        lim = self._bound[name]
        out = np.abs(a) > lim
        if out.any():
            i = _first(out)
            raise MeasurementError(f"measurement {self._entry(name, i)}: got {a[i]:.6g}{_unit(name, i, unit)}; "
                                   f"must be within ± {lim:.6g}{_unit(name, i, unit)}", name)

    def _entry(self, name, i) -> str:
        """``q_joints[3] (l_knee)``, ``ankle_wrench[0, 2] (left f_z)``, ``base_pos[1]``."""
        idx = ", ".join(str(k) for k in i)
        if name in ("q_joints", "v_joints"):
            return f"{name}[{idx}] ({self.robot.joint_names[i[0]]})"
        if name == "ankle_wrench":
            return f"{name}[{idx}] ({('left', 'right')[i[0]]} {_WRENCH[i[1]]})"
        return f"{name}[{idx}]"


def _get(m, name):
    try:
        return getattr(m, name)
    except AttributeError:
        raise MeasurementError(f"measurement: has no field '{name}' (a viip Measurement has "
                               f"{', '.join(n for n, _ in FIELDS)})", name) from None


def _first(mask: np.ndarray) -> tuple:
    return tuple(int(k) for k in np.argwhere(mask)[0])


def _shape(shape) -> str:
    return "(" + ", ".join(str(d) for d in shape) + ("," if len(shape) == 1 else "") + ")"


def _unit(name, i, unit) -> str:
    if name == "ankle_wrench":
        return " N" if i[1] < 3 else " N m"
    return f" {unit}" if unit else ""


def _show(raw) -> str:
    text = repr(raw)
    return text if len(text) <= 40 else text[:37] + "..."
