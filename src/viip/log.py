"""Run logs: a fast per-tick recorder, the on-disk format, and its loader.

A *run folder* holds one simulation run::

    runs/<name>/
        log.npz        every logged array (this module; format in docs/log-format.md)
        config.json    the parameters the run was started with (free form, see docs)
        metrics.json   the numbers computed from the log (viip.analysis.metrics)

Recording
---------
``RunLog`` preallocates one array per field and grows them by doubling, so recording a
tick is an index bump plus one numpy slice assignment per field::

    log = RunLog(schema_fields(nq=model.nq, nu=model.nu), capacity_hint=10_000)
    for ...:                      # one control tick
        i = log.next()
        log["t"][i] = t
        log["com"][i] = com       # write into the preallocated row
    log.save(run_dir, extra={"phase_names": names, "mass": m, "g": 9.81, ...})

Do not keep a reference to ``log[name]`` across calls to ``next()``: a growth replaces
the arrays. Rows that were never written hold NaN (float), False (bool) or 0 (int).

Loading
-------
``load_log(run_dir)`` returns a read-only ``Log``: a mapping of field name to array that
also allows attribute access (``log.t``, ``log["com"]``), plus ``log.config`` and
``log.metrics`` (dicts; empty if the JSON file is absent).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .errors import LogFormatError, ParameterError
from .files import atomic_write, ensure_dir
from .readers import NUMBER, NUMBER_OR_NULL, OBJECT, STRING, check_types, npz_headers, read_json, read_npz_members

SCHEMA_VERSION = 1

LOG_FILE = "log.npz"
CONFIG_FILE = "config.json"
METRICS_FILE = "metrics.json"

#: allowed values of metrics.json "status"
STATUSES = ("ok", "fell", "diverged", "interrupted", "faulted", "failed")
#: where an interrupted run stopped (metrics.json "stage")
STAGES = ("loop", "save", "plots")
#: the metrics.json keys viip's readers use, by type
METRICS_TYPES = {"status": STATUSES, "reason": STRING, "stage": STAGES, "wall_time_s": NUMBER,
                 "realtime_factor": NUMBER_OR_NULL}


@dataclass(frozen=True)
class FieldSpec:
    """One entry of the log schema.

    shape: trailing shape; ints are fixed, strings are sizes named per run
    ("nq", "nu", "B" residual blocks, "P" phases). ``per_tick`` fields have a leading
    N (ticks) axis in front of ``shape``. ``kind``: "f" float64, "i" int64, "b" bool,
    "U" str.
    """

    shape: tuple
    kind: str
    per_tick: bool
    required: bool
    unit: str
    doc: str


def _f(shape, unit, doc, required=True):
    return FieldSpec(tuple(shape), "f", True, required, unit, doc)


#: The log schema, version 1. docs/log-format.md is the prose version of this table.
SCHEMA: dict[str, FieldSpec] = {
    # --- per tick ---------------------------------------------------------------
    "t": _f((), "s", "simulation time of the tick"),
    "phase": FieldSpec((), "i", True, True, "-", "motion phase id, index into phase_names"),
    "com": _f((3,), "m", "centre of mass position (truth)"),
    "com_vel": _f((3,), "m/s", "centre of mass velocity (truth)"),
    "com_ref": _f((3,), "m", "centre of mass reference; NaN where undefined"),
    "zmp": _f((2,), "m", "ZMP measured from the ankle force sensors; NaN when no foot in contact"),
    "zmp_true": _f((2,), "m", "true ZMP: centre of pressure of the floor contact forces (truth); NaN without contact",
                   required=False),
    "zmp_ref": _f((2,), "m", "ZMP reference; NaN in flight"),
    "grf": _f((3,), "N", "total ground reaction force (truth)"),
    "contact": FieldSpec((2,), "b", True, True, "-", "[left, right] sole touches the floor with positive normal force (truth)"),
    "floor_z": _f((), "m", "floor height under the robot"),
    "sole_fz": _f((2,), "N", "[left, right] the floor's vertical force on each sole (truth)", required=False),
    "q": _f(("nq",), "m, -, rad", "pinocchio configuration: base xyz, quaternion xyzw, joints", required=False),
    "tau": _f(("nu",), "N*m", "applied joint torques", required=False),
    "tau_clipped": FieldSpec((), "i", True, False, "-", "number of joints clipped at their torque limit this tick"),
    "sole_pos": _f((2, 3), "m", "sole-centre positions [left, right]"),
    "sole_yaw": _f((2,), "rad", "sole yaw [left, right]", required=False),
    "torso_tilt": _f((), "rad", "angle between the torso z axis and world z", required=False),
    "fz_ref": _f((), "N", "vertical force reference; NaN in flight"),
    "ang_mom": _f((3,), "kg*m^2/s", "centroidal angular momentum (truth)", required=False),
    "residual": _f(("B",), "-", "per-constraint-block residual norms; NaN when the block is inactive", required=False),
    # the base estimator's output beside the truth (runs with --estimator ekf)
    "base_pos_est": _f((3,), "m", "base position, the estimator's (its world: x = y = 0 at the base, z = 0 at the "
                       "soles when it started)", required=False),
    "base_quat_est": _f((4,), "-", "base orientation, the estimator's, quaternion x y z w, world <- base",
                        required=False),
    "base_vel_est": _f((3,), "m/s", "base origin velocity, world frame, the estimator's", required=False),
    "base_vel": _f((3,), "m/s", "base origin velocity, world frame (truth)", required=False),
    "com_vel_est": _f((3,), "m/s", "centre of mass velocity, the estimator's", required=False),
    "est_cov": _f((21,), "SI", "the filter's covariance diagonal (rotation, velocity, position, 2 footholds, gyro "
                  "bias, accelerometer bias; IMU frame quantities, docs/estimation.md)", required=False),
    "est_cov_rv": _f((6, 6), "SI", "the filter's covariance of its rotation and velocity errors (the NEES of "
                     "viip.analysis.estimate)", required=False),
    "est_flags": FieldSpec((), "i", True, False, "-", "the estimator's flag bits (viip.estimation.Flag)"),
    "fault": FieldSpec((), "b", True, False, "-", "the controller held its last good posture (a refused measurement)"),
    "leg_force": _f((2,), "N", "MVIIP leg forces [K, S] (step)", required=False),
    "leg_length": _f((2,), "m", "MVIIP leg lengths [K, S] (step)", required=False),
    "leg_ref_length": _f((2,), "m", "MVIIP leg reference lengths [K, S] (step)", required=False),
    "capture_point": _f((2,), "m", "the controller's capture point p + p'/omega, world xy (stepping stand, walk)",
                        required=False),
    "step_decision": _f((), "-", "the controller's decision: 0 standing, 1 stepping (stepping stand, walk)",
                        required=False),
    "swing_leg": _f((), "-", "the swing leg of the step in progress: 0 left, 1 right, NaN none", required=False),
    "landing_target": _f((2,), "m", "the swing foot's landing point, world xy; NaN when not stepping",
                         required=False),
    # --- static -----------------------------------------------------------------
    "schema_version": FieldSpec((), "i", False, True, "-", "log format version"),
    "phase_names": FieldSpec(("P",), "U", False, True, "-", "phase names; index = phase id"),
    "sole_half_extents": FieldSpec((2,), "f", False, True, "m", "sole half length, half width"),
    "tau_limit": FieldSpec(("nu",), "f", False, False, "N*m", "joint torque limits"),
    "velocity_limit": FieldSpec(("nu",), "f", False, False, "rad/s", "joint speed limits (inf: none)"),
    "joint_names": FieldSpec(("nu",), "U", False, False, "-", "joint names, in the order of tau and q[7:]"),
    "residual_names": FieldSpec(("B",), "U", False, False, "-", "names of the residual blocks"),
    "mass": FieldSpec((), "f", False, True, "kg", "total mass"),
    "g": FieldSpec((), "f", False, True, "m/s^2", "gravity magnitude (positive)"),
}

_KIND_DTYPE = {"f": np.float64, "i": np.int64, "b": np.bool_}

#: what load_log reads at most: N ticks (33 min at 1 kHz; a `viip` run has at most 600 000),
#: the named sizes, the characters of a name; every member's size follows from N and these
MAX_TICKS = 2_000_000
MAX_SIZES = {"nq": 512, "nu": 512, "B": 64, "P": 64}
MAX_NAME = 64

#: the config.json keys viip's readers use, by type (viip.readers.check_types)
CONFIG_TYPES = {
    "motion": STRING, "robot": STRING, "model": STRING, "support_side": ("left", "right"),
    "kick_side": ("left", "right"), "push_dir": STRING, "events": OBJECT, "design_values": OBJECT,
    **{k: NUMBER for k in ("height", "push", "push_time", "liftoff_height", "stoop_depth", "jump_height",
                           "landing_depth", "landing_height", "ground_offset", "increment_time", "dt", "duration",
                           "stance", "increment", "step_length", "mass", "g")},
}


#: the per-tick fields of a run on the base estimator
ESTIMATE_FIELDS = ("base_pos_est", "base_quat_est", "base_vel_est", "base_vel", "com_vel_est", "est_cov", "est_cov_rv",
                   "est_flags")


def schema_fields(nq: int | None = None, nu: int | None = None, n_residual: int | None = None,
                  include: tuple[str, ...] | None = None,
                  estimate: bool = False) -> dict[str, tuple[tuple[int, ...], Any]]:
    """The per-tick fields of the schema in the form ``RunLog`` takes.

    Optional fields are included when their size is given: ``q`` with ``nq``; ``tau``
    and ``tau_clipped`` with ``nu``; ``residual`` with ``n_residual``. ``sole_yaw``,
    ``torso_tilt`` and ``ang_mom`` are included unless ``include`` is given, in which
    case ``include`` lists exactly the optional fields wanted (sizes still needed).
    ``estimate`` adds ``ESTIMATE_FIELDS``.
    """
    sizes = {"nq": nq, "nu": nu, "B": n_residual}
    needs = {"q": "nq", "tau": "nu", "tau_clipped": "nu", "residual": "B"}
    default_optional = ("sole_yaw", "torso_tilt", "ang_mom", "zmp_true", "sole_fz") + tuple(k for k, s in needs.items() if sizes[s] is not None)
    wanted = (default_optional if include is None else tuple(include)) + (ESTIMATE_FIELDS if estimate else ())
    out: dict[str, tuple[tuple[int, ...], Any]] = {}
    for name, spec in SCHEMA.items():
        if not spec.per_tick:
            continue
        if not spec.required and name not in wanted:
            continue
        shape = []
        for d in spec.shape:
            if isinstance(d, str):
                if sizes[d] is None:
                    raise ParameterError(f"schema_fields: field {name!r} needs size {d!r}")
                d = int(sizes[d])
            shape.append(d)
        out[name] = (tuple(shape), _KIND_DTYPE[spec.kind])
    return out


# ---------------------------------------------------------------------------------------
# recorder
# ---------------------------------------------------------------------------------------


def _fill_value(dtype: np.dtype):
    if dtype.kind in "fc":
        return np.nan
    if dtype.kind == "b":
        return False
    return 0


class RunLog:
    """Chunk-preallocated recorder of per-tick arrays.

    Parameters
    ----------
    fields : dict
        name -> (per-tick shape tuple, dtype), e.g. ``{"com": ((3,), float)}``; a bare
        shape tuple means float64. ``schema_fields()`` gives the standard set.
    capacity_hint : int
        Initial number of rows; the arrays double when full.

    Usage: ``i = log.next()`` then ``log[name][i] = value`` (or ``log.buf[name][i]``).
    ``len(log)`` is the number of rows taken so far.
    """

    __slots__ = ("buf", "_n", "_cap", "_specs")

    def __init__(self, fields: Mapping[str, Any], capacity_hint: int = 1024):
        if not fields:
            raise ParameterError("RunLog: no fields given")
        self._cap = max(1, int(capacity_hint))
        self._n = 0
        self._specs: dict[str, tuple[tuple[int, ...], np.dtype]] = {}
        self.buf: dict[str, np.ndarray] = {}
        for name, spec in fields.items():
            if not isinstance(name, str) or not name.isidentifier():
                raise ParameterError(f"RunLog: field name {name!r} is not a Python identifier")
            if isinstance(spec, tuple) and len(spec) == 2 and isinstance(spec[0], tuple):
                shape, dtype = spec
            elif isinstance(spec, tuple) and all(isinstance(d, (int, np.integer)) for d in spec):
                shape, dtype = spec, np.float64
            else:
                raise ParameterError(f"RunLog: field {name!r}: expected (shape tuple, dtype) or a shape tuple, got {spec!r}")
            shape = tuple(int(d) for d in shape)
            dtype = np.dtype(dtype)
            if dtype.kind not in "fbiu":
                raise ParameterError(f"RunLog: field {name!r}: dtype {dtype} is not numeric or bool")
            self._specs[name] = (shape, dtype)
            self.buf[name] = np.full((self._cap, *shape), _fill_value(dtype), dtype=dtype)

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, name: str) -> np.ndarray:
        """The full preallocated array of a field (rows >= len(self) are unused)."""
        return self.buf[name]

    def __contains__(self, name: object) -> bool:
        return name in self.buf

    @property
    def fields(self) -> tuple[str, ...]:
        return tuple(self.buf)

    def next(self) -> int:
        """Take the next row and return its index; grows the arrays if full."""
        i = self._n
        if i >= self._cap:
            self._grow(i + 1)
        self._n = i + 1
        return i

    def seek(self, n: int) -> None:
        """Take the rows up to ``n`` (written into ``buf`` in place, by the compiled loop);
        ``n`` within the arrays and not before the rows already taken."""
        n = int(n)
        if not self._n <= n <= self._cap:
            raise ParameterError(f"RunLog.seek: n: got {n}; must be in [{self._n}, {self._cap}]")
        self._n = n

    def truncate(self, n: int) -> None:
        """Keep the first ``n`` rows: the rows taken after them are unused again (a run that a
        signal stopped between taking a row and writing it gives that row back)."""
        n = max(0, int(n))
        if n < self._n:
            for name, (shape, dtype) in self._specs.items():
                self.buf[name][n:self._n] = _fill_value(dtype)
            self._n = n

    def append(self, **values) -> int:
        """Convenience: take a row and write the given fields (slower than next())."""
        i = self.next()
        buf = self.buf
        for name, v in values.items():
            buf[name][i] = v
        return i

    def _grow(self, need: int) -> None:
        cap = max(need, 2 * self._cap)
        for name, (shape, dtype) in self._specs.items():
            new = np.full((cap, *shape), _fill_value(dtype), dtype=dtype)
            new[: self._n] = self.buf[name][: self._n]
            self.buf[name] = new
        self._cap = cap

    def finish(self) -> "RunLog":
        """Trim the arrays to the rows used (copies; later next() calls grow again)."""
        if self._cap != self._n:
            for name in self.buf:
                self.buf[name] = self.buf[name][: self._n].copy()
            self._cap = self._n
        return self

    def arrays(self) -> dict[str, np.ndarray]:
        """Views of the used rows of every field."""
        return {name: a[: self._n] for name, a in self.buf.items()}

    def _assemble(self, extra: Mapping[str, Any] | None, validate: bool) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {"schema_version": np.asarray(SCHEMA_VERSION, dtype=np.int64)}
        out.update(self.arrays())
        for name, v in (extra or {}).items():
            if name in out:
                raise ParameterError(f"RunLog.save: extra key {name!r} collides with a logged field")
            if not isinstance(name, str) or not name.isidentifier():
                raise ParameterError(f"RunLog.save: extra key {name!r} is not a Python identifier")
            a = np.asarray(v)
            if a.dtype.kind == "O":
                raise ParameterError(f"RunLog.save: extra {name!r} is an object array (only numbers, bools and str can be stored)")
            out[name] = a
        if validate:
            validate_arrays(out, where="RunLog.save")
        return out

    def save(self, run_dir: str | os.PathLike, extra: Mapping[str, Any] | None = None,
             validate: bool = True) -> Path:
        """Trim, then write ``run_dir/log.npz`` (compressed, atomic); returns its path.

        ``extra`` holds the static arrays and scalars (``phase_names``,
        ``sole_half_extents``, ``mass``, ``g``, ``tau_limit``, ``residual_names``, ...).
        With ``validate`` the result must satisfy the schema (``validate_arrays``).
        """
        self.finish()
        arrays = self._assemble(extra, validate)
        run_dir = Path(run_dir)
        path = run_dir / LOG_FILE
        ensure_dir(run_dir, what="run log")
        atomic_write(path, lambda f: np.savez_compressed(f, **arrays), binary=True)
        return path

    def to_log(self, extra: Mapping[str, Any] | None = None, config: Mapping | None = None,
               metrics: Mapping | None = None, validate: bool = True) -> "Log":
        """The ``Log`` that ``save`` + ``load_log`` would give, without touching disk."""
        arrays = {k: np.array(v) for k, v in self._assemble(extra, validate).items()}
        return Log(arrays, config=config, metrics=metrics)


# ---------------------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------------------


def validate_arrays(arrays: Mapping[str, np.ndarray], where: str = "log", strict: bool = True) -> None:
    """Check arrays against SCHEMA; raises ValueError listing every problem.

    Checks schema_version, that all per-tick fields share N, the fixed trailing shapes,
    the named sizes (nq, nu, B, P) are consistent across fields, and dtype kinds.
    With ``strict`` the required fields must be present. Unknown keys are allowed.
    """
    problems: list[str] = []
    if "schema_version" not in arrays:
        raise LogFormatError(f"{where}: no 'schema_version' (not a viip run log)")
    try:
        ver = int(np.asarray(arrays["schema_version"]))
    except (TypeError, ValueError):
        raise LogFormatError(f"{where}: 'schema_version' is not an integer scalar") from None
    if ver != SCHEMA_VERSION:
        raise LogFormatError(f"{where}: unknown schema_version {ver}; this viip reads version {SCHEMA_VERSION}")
    if "t" not in arrays:
        raise LogFormatError(f"{where}: no 't' field")
    n = np.asarray(arrays["t"]).shape[0] if np.asarray(arrays["t"]).ndim == 1 else None
    if n is None:
        raise LogFormatError(f"{where}: 't' must be 1-D, has shape {np.asarray(arrays['t']).shape}")
    if strict:
        missing = [k for k, s in SCHEMA.items() if s.required and k not in arrays]
        if missing:
            problems.append(f"missing required field(s): {', '.join(missing)}")
    if "residual" in arrays and "residual_names" not in arrays:
        problems.append("'residual' is present without 'residual_names'")
    sizes: dict[str, tuple[int, str]] = {}
    for name, spec in SCHEMA.items():
        if name not in arrays:
            continue
        a = np.asarray(arrays[name])
        lead = (n,) if spec.per_tick else ()
        if a.ndim != len(lead) + len(spec.shape):
            want = "(N, " + ", ".join(map(str, spec.shape)) + ")" if spec.per_tick else str(spec.shape)
            problems.append(f"'{name}' has shape {a.shape}, expected {want}")
            continue
        if spec.per_tick and a.shape[0] != n:
            problems.append(f"'{name}' has {a.shape[0]} rows, 't' has {n}")
        for d, got in zip(spec.shape, a.shape[len(lead):]):
            if isinstance(d, str):
                if d in sizes and sizes[d][0] != got:
                    problems.append(f"size {d}: '{name}' has {got}, '{sizes[d][1]}' has {sizes[d][0]}")
                sizes.setdefault(d, (got, name))
            elif d != got:
                problems.append(f"'{name}' has shape {a.shape}, expected trailing {spec.shape}")
        ok = {"f": "fiu", "i": "iu", "b": "b", "U": "US"}[spec.kind]
        if a.dtype.kind not in ok:
            problems.append(f"'{name}' has dtype {a.dtype}, expected kind {spec.kind!r}")
    if problems:
        raise LogFormatError(f"{where}: invalid run log: " + "; ".join(problems))


# ---------------------------------------------------------------------------------------
# loaded log
# ---------------------------------------------------------------------------------------


class Log(Mapping):
    """Read-only view of a run log: a mapping name -> array with attribute access.

    0-d arrays (``mass``, ``g``, ``schema_version``) come back as Python scalars; other
    arrays are read-only numpy arrays. ``config`` and ``metrics`` are dicts (empty if the
    run folder had no such file); ``run_dir`` is the folder (None if built in memory).
    """

    def __init__(self, arrays: Mapping[str, np.ndarray], config: Mapping | None = None,
                 metrics: Mapping | None = None, run_dir: Path | None = None):
        data = {}
        for k, v in arrays.items():
            a = np.asarray(v).view()  # a view: freezing it leaves the caller's array alone
            a.flags.writeable = False
            data[k] = a
        object.__setattr__(self, "_data", data)
        object.__setattr__(self, "config", dict(config or {}))
        object.__setattr__(self, "metrics", dict(metrics or {}))
        object.__setattr__(self, "run_dir", None if run_dir is None else Path(run_dir))

    def __getitem__(self, name: str):
        a = self._data[name]
        return a.item() if a.ndim == 0 else a

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            return self[name]
        except KeyError:
            raise AttributeError(f"run log has no field {name!r} (fields: {', '.join(sorted(self._data))})") from None

    def __setattr__(self, name, value):
        raise AttributeError("Log is read-only")

    def __repr__(self) -> str:
        where = f" from {self.run_dir}" if self.run_dir else ""
        return f"<viip Log{where}: {self.n_ticks} ticks, fields {sorted(self._data)}>"

    @property
    def n_ticks(self) -> int:
        return int(self._data["t"].shape[0]) if "t" in self._data else 0

    @property
    def dt(self) -> float:
        """Median tick period (NaN for fewer than 2 ticks)."""
        t = self._data.get("t")
        if t is None or t.shape[0] < 2:
            return float("nan")
        return float(np.median(np.diff(t)))


def load_log(run_dir: str | os.PathLike, strict: bool = True) -> Log:
    """Load a run folder (or its ``log.npz``) into a read-only ``Log``.

    Only the schema's members are read (others are ignored, not read), each after its
    header has shown it the size the schema gives for the log's tick count (at most
    ``MAX_TICKS``, sizes at most ``MAX_SIZES``); ``t`` must be finite and increasing;
    config.json and metrics.json are bounded (viip.readers) and the keys viip reads are
    checked by type (``CONFIG_TYPES``, ``METRICS_TYPES``).

    Raises FileNotFoundError if the folder or its log.npz is missing, LogFormatError (a
    ValueError) for anything else: not a readable viip log, an unknown schema_version, a
    broken schema (see ``validate_arrays``; ``strict=False`` tolerates missing required
    fields), a member too large, bad JSON or a value of the wrong type.
    """
    p = Path(run_dir)
    if p.is_file() and p.suffix == ".npz":
        p = p.parent
        npz = Path(run_dir)
    else:
        npz = p / LOG_FILE
    if not p.exists():
        raise FileNotFoundError(f"run folder {p} does not exist")
    if not p.is_dir():
        raise FileNotFoundError(f"{p} is not a run folder (not a directory)")
    if not npz.is_file():
        raise FileNotFoundError(f"{p} is not a run folder: {npz.name} is missing")
    headers = {k: h for k, h in npz_headers(npz).items() if k in SCHEMA}
    _bound(headers, str(npz))
    version = {k: headers[k] for k in ("schema_version",) if k in headers}
    try:  # zero-stride views of the declared shapes: no memory
        stand_ins = {k: np.broadcast_to(np.zeros((), dtype), shape) for k, (shape, dtype) in headers.items()}
    except ValueError as e:  # a shape too big to address
        raise LogFormatError(f"{npz}: invalid run log ({e})") from None
    stand_ins.update(read_npz_members(npz, version))
    validate_arrays(stand_ins, where=str(npz), strict=strict)  # shapes and kinds, before any data is read
    arrays = read_npz_members(npz, headers)
    t = arrays["t"]
    if t.size and not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise LogFormatError(f"{npz}: invalid run log: 't' must be finite and increasing")
    config = read_json(p / CONFIG_FILE)
    check_types(config, CONFIG_TYPES, str(p / CONFIG_FILE))
    metrics = read_json(p / METRICS_FILE)
    check_types(metrics, METRICS_TYPES, str(p / METRICS_FILE))
    return Log(arrays, config=config, metrics=metrics, run_dir=p)


def _bound(headers: dict, where: str) -> None:
    """Every member no larger than the schema allows for the log's tick count."""
    t = headers.get("t")
    n = t[0][0] if t is not None and len(t[0]) == 1 else 0
    if n > MAX_TICKS:
        raise LogFormatError(f"{where}: {n} ticks; viip reads logs of at most {MAX_TICKS}")
    for name, (shape, dtype) in headers.items():
        spec = SCHEMA[name]
        if dtype.kind not in "fiubUS" or dtype.itemsize > (4 * MAX_NAME if dtype.kind in "US" else 8):
            raise LogFormatError(f"{where}: '{name}' has dtype {dtype}; not a run log field")
        lead = (n,) if spec.per_tick else ()
        if len(shape) != len(lead) + len(spec.shape) or (spec.per_tick and shape[0] != n):
            continue  # validate_arrays names it
        for d, got in zip(spec.shape, shape[len(lead):]):
            if got > (MAX_SIZES[d] if isinstance(d, str) else d):
                raise LogFormatError(f"{where}: '{name}' has shape {shape}; size {d} is at most "
                                     f"{MAX_SIZES[d] if isinstance(d, str) else d}")


# ---------------------------------------------------------------------------------------
# JSON
# ---------------------------------------------------------------------------------------


def to_jsonable(obj: Any) -> Any:
    """Convert numpy scalars/arrays, tuples, Paths to JSON types; NaN/inf -> None."""
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return to_jsonable(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, (bool, int, str)) or obj is None:
        return obj
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"to_jsonable: cannot convert {type(obj).__name__} to JSON")


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Write ``obj`` as JSON (numpy converted, NaN -> null, sorted keys, indent 2), atomically."""
    path = Path(path)
    text = json.dumps(to_jsonable(obj), sort_keys=True, indent=2, allow_nan=False) + "\n"
    ensure_dir(path.parent, what="JSON")
    atomic_write(path, lambda f: f.write(text), binary=False)
    return path


def write_metrics(run_dir: str | os.PathLike, metrics: Mapping[str, Any], status: str = "ok",
                  reason: str = "", stage: str | None = None) -> Path:
    """Write ``run_dir/metrics.json``: the metrics plus ``status`` (one of STATUSES),
    ``reason`` and, for an interrupted run, the ``stage`` it stopped in (one of STAGES)."""
    if status not in STATUSES:
        raise ParameterError(f"status must be one of {STATUSES}, got {status!r}")
    if stage is not None and stage not in STAGES:
        raise ParameterError(f"stage must be one of {STAGES}, got {stage!r}")
    for k in ("status", "reason", "stage"):
        if k in metrics:
            raise ParameterError(f"metrics already contain key {k!r}; pass it as an argument")
    extra = {"stage": stage} if stage is not None else {}
    return write_json(Path(run_dir) / METRICS_FILE, {**metrics, "status": status, "reason": str(reason), **extra})
