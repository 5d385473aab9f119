"""Headless rendering: EGL, falling back to OSMesa; frames, snapshot sheets, video.

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` once, when ``mujoco`` is first
imported. ``import viip`` sets ``MUJOCO_GL=egl`` unless the user set it; commands that
render call ``ensure_backend()`` before they import mujoco: it probes EGL in a
subprocess and, if EGL does not work, switches to OSMesa. A value the user set is respected.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

_PROBE = (
    "import mujoco\n"
    "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/></worldbody></mujoco>')\n"
    "r = mujoco.Renderer(m, 16, 16)\n"
    "d = mujoco.MjData(m); mujoco.mj_forward(m, d); r.update_scene(d); r.render(); r.close()\n"
)

BACKENDS = ("egl", "osmesa")


class RenderError(RuntimeError):
    """No headless OpenGL backend works on this machine."""


def _probe(backend: str) -> tuple[bool, str]:
    env = dict(os.environ, MUJOCO_GL=backend)
    if backend == "osmesa":
        env.setdefault("PYOPENGL_PLATFORM", "osmesa")
    try:
        # -P: not the working directory on the path (a stray select.py there must not break the probe)
        r = subprocess.run([sys.executable, "-P", "-c", _PROBE], env=env, capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return False, str(exc)
    return r.returncode == 0, (r.stderr.strip().splitlines() or [""])[-1]


def ensure_backend() -> str:
    """Select a working headless backend (sets MUJOCO_GL); returns its name."""
    chosen = os.environ.get("MUJOCO_GL")
    if chosen and os.environ.get("VIIP_DEFAULT_GL") != "1":
        return chosen  # the user's choice
    if os.environ.get("VIIP_GL_CHECKED") == chosen and chosen:
        return chosen
    if "mujoco" in sys.modules:
        # too late to switch in this process: keep the default if it works
        ok, err = _probe(chosen or "egl")
        if not ok:
            raise RenderError(f"MUJOCO_GL={chosen}: {err}; set MUJOCO_GL=osmesa (Debian: libosmesa6) and run again")
        os.environ["VIIP_GL_CHECKED"] = chosen
        return chosen
    errors = []
    for b in BACKENDS:
        ok, err = _probe(b)
        if ok:
            os.environ["MUJOCO_GL"] = b
            os.environ["VIIP_GL_CHECKED"] = b
            if b == "osmesa":
                os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
            return b
        errors.append(f"{b}: {err}")
    raise RenderError("no headless OpenGL backend works (" + "; ".join(errors) + "); install Debian's "
                      "libegl1 (EGL) or libosmesa6 (OSMesa), or set MUJOCO_GL")


def check_backend() -> None:
    """For `make`: say which backend rendering will use (never fails the build)."""
    try:
        print(f"viip: headless rendering uses MUJOCO_GL={ensure_backend()}")
    except RenderError as exc:
        print(f"viip: warning: {exc}", file=sys.stderr)


class FrameRenderer:
    """Renders frames of a MuJoCo model from a named camera (or a free camera)."""

    def __init__(self, model, width=480, height=360, camera="side"):
        ensure_backend()
        import mujoco

        self.mujoco = mujoco
        self.model = model
        self.renderer = mujoco.Renderer(model, height, width)
        cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) if camera else -1
        self.camera = cid if cid >= 0 else -1

    def render(self, data) -> np.ndarray:
        self.renderer.update_scene(data, camera=self.camera)
        return self.renderer.render().copy()

    def close(self):
        self.renderer.close()
