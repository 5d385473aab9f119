"""Physics settings of the MuJoCo harness: named presets of the timestep and the constraint
solver, defined once here (the CLI's ``--physics``, the scenarios' ``physics=``, the bench).

``model``  the scene's own options (hoap1: 0.5 ms, Newton, tolerance 1e-8), the default;
``fast``   1 ms, conjugate gradient, tolerance 1e-6: one physics step per 1 kHz control
           period, and CG's step 3 µs cheaper than Newton's on the default jump's states
           replayed (21.2 -> 18.2 µs; 22.4 -> 21.5 in the closed loop). The default jump runs
           at 31.1x real time against 18.7x (bench-s25, docs/benchmarks.md). Validated by
           re-measuring every motion's targets (``bench/physics_settings.py``, docs/benchmarks.md,
           "Physics settings").

``--physics-dt`` (``physics_dt=``) overrides a preset's timestep.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParameterError


@dataclass(frozen=True)
class PhysicsSetting:
    """What a preset changes in ``MjModel.opt`` (None: the scene's own value)."""

    timestep: float | None = None
    solver: str | None = None      # "Newton", "CG" or "PGS" (mjtSolver without its prefix)
    tolerance: float | None = None
    integrator: str | None = None  # "Euler", "RK4", "implicit" or "implicitfast" (mjtIntegrator)

    def apply(self, opt) -> None:
        import mujoco  # here: the CLI's parser reads PHYSICS without loading MuJoCo

        if self.timestep is not None:
            opt.timestep = self.timestep
        if self.solver is not None:
            opt.solver = getattr(mujoco.mjtSolver, f"mjSOL_{self.solver.upper()}")
        if self.tolerance is not None:
            opt.tolerance = self.tolerance
        if self.integrator is not None:
            opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{self.integrator.upper()}")


PHYSICS = {
    "model": PhysicsSetting(),
    "fast": PhysicsSetting(timestep=0.001, solver="CG", tolerance=1e-6),
}


def physics_setting(name: str) -> PhysicsSetting:
    """The preset ``name``, or ParameterError naming the allowed ones."""
    try:
        return PHYSICS[name]
    except (KeyError, TypeError):
        raise ParameterError(f"physics: got {name!r}; must be one of {', '.join(PHYSICS)}") from None


def describe(opt) -> dict:
    """The options a run simulated with, for its config.json."""
    import mujoco

    solver = mujoco.mjtSolver(int(opt.solver)).name.removeprefix("mjSOL_")
    return {"physics_dt": float(opt.timestep), "physics_solver": solver, "physics_tolerance": float(opt.tolerance)}
