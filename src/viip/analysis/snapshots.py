"""Rendered frames of a run, replayed from its log (the paper's Fig. 6), headless.

The log's ``q`` (pinocchio order) and ``floor_z`` are put into a MuJoCo model of the
robot (``MujocoSim``: its model, state converter and movable floor) and drawn with
``viip.render.FrameRenderer``; no physics is stepped (``mj_forward`` only), so the
frames show exactly the logged states.

``snapshot_times`` picks the instants (the jump's events plus evenly spread fillers),
``render_snapshots`` draws them on one PNG sheet, ``render_video`` replays the log as an
MP4 in real time (imageio + imageio-ffmpeg).
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..files import atomic_path, ensure_dir, save_figure_atomic

#: jump events shown on the sheet, most important first (kept when n is small)
_EVENT_PRIORITY = ("aerial", "apex", "touchdown", "max_compression", "stoop_bottom", "settled", "stoop_start")
EVENT_LABELS = {"stoop_start": "start", "stoop_bottom": "stoop bottom", "aerial": "lift-off", "apex": "apex",
                "touchdown": "touchdown", "max_compression": "max compression", "settled": "settled"}


def _config(log) -> Mapping:
    return getattr(log, "config", None) or {}


def _events(log: Mapping) -> dict[str, int]:
    """Event name -> tick of a jump log (empty for other motions)."""
    names = [str(s) for s in np.atleast_1d(np.asarray(log["phase_names"]))] if "phase_names" in log else []
    if "aerial" not in names and "stoop" not in names:
        return {}
    from .jump import jump_events

    ev = jump_events(log, _config(log))
    return {k: v for k, v in ev.as_dict().items() if v is not None}


def _fill(ticks: list[int], t: np.ndarray, k: int) -> list[int]:
    """Add ``k`` ticks spread over the gaps between the sorted ``ticks``, each gap split evenly,
    gaps getting fillers in proportion to their length (largest share first)."""
    if k <= 0 or len(ticks) < 2:
        return ticks
    gaps = [(t[b] - t[a]) for a, b in zip(ticks[:-1], ticks[1:])]
    count = [0] * len(gaps)
    for _ in range(k):
        j = max(range(len(gaps)), key=lambda g: gaps[g] / (count[g] + 1))
        count[j] += 1
    out = set(ticks)
    for (a, b), c in zip(zip(ticks[:-1], ticks[1:]), count):
        out.update(_ticks_for(t, [t[a] + (t[b] - t[a]) * r / (c + 1) for r in range(1, c + 1)]))
    return sorted(out)


def jump_snapshot_ticks(log: Mapping, n: int = 8) -> tuple[list[int], dict[int, str]]:
    """Tick indices of ``snapshot_times`` and the event label of the ticks that are events."""
    t = np.asarray(log["t"], dtype=float)
    if t.size == 0:
        return [], {}
    n = max(1, int(n))
    ev = _events(log)
    start = ev.pop("stoop_start", 0)
    settled = ev.pop("settled", None)
    if settled is not None and settled >= ev.get("max_compression", -1):
        end, end_label = settled, EVENT_LABELS["settled"]
    else:  # never settled: show to the end
        end, end_label = t.size - 1, "end"
    # keep the events by priority, at most n, always the first and last instant
    chosen: dict[int, str] = {start: EVENT_LABELS["stoop_start"]}
    if n >= 2:
        chosen[end] = end_label
    for name in _EVENT_PRIORITY:
        if len(chosen) >= n:
            break
        i = ev.get(name)
        if i is not None and start <= i <= end and i not in chosen:
            chosen[i] = EVENT_LABELS[name]
    ticks = _fill(sorted(chosen), t, n - len(chosen))
    return ticks, chosen


def snapshot_times(log: Mapping, n: int = 8) -> list[float]:
    """``n`` instants (s, tick times) from the start of the stoop to the settled end.

    For a jump log they include one per event: stoop bottom, lift-off (first ``aerial``
    tick), apex, touchdown, maximum compression and settled (see
    ``viip.analysis.jump.jump_events``; "settled" needs ``log.config["landing_height"]``,
    else the last tick), the rest spread evenly over the longest gaps. Other logs: evenly
    spread from the first to the last tick. Fewer than ``n`` if the log is that short.
    """
    ticks, _ = jump_snapshot_ticks(log, n)
    t = np.asarray(log["t"], dtype=float)
    return [float(t[i]) for i in ticks]


# ---------------------------------------------------------------------------------------
# replay
# ---------------------------------------------------------------------------------------


def _robot_of(log: Mapping, robot):
    """The robot to replay: ``robot`` (a Robot or a bundled name) when given, else the
    scene saved in the run folder, else the bundled robot the config names."""
    from viip.model.loading import load_robot

    if robot is not None and not isinstance(robot, str):
        return robot
    cfg = _config(log)
    run_dir = getattr(log, "run_dir", None)
    if robot is None and run_dir is not None and (run_dir / "scene.xml").is_file():
        return load_robot(run_dir / "scene.xml", feet=cfg.get("feet"))
    return load_robot(robot or cfg.get("robot") or "hoap1")


class _Replay:
    """A MuJoCo model of the log's robot that is posed from logged ticks and rendered."""

    def __init__(self, log: Mapping, robot, camera: str, size: tuple[int, int]):
        if "q" not in log:
            raise ValueError("the log has no 'q' field (configuration): it cannot be replayed")
        from viip.render import FrameRenderer, ensure_backend

        ensure_backend()  # before mujoco is imported
        import mujoco

        from viip.sim.harness import MujocoSim

        robot = _robot_of(log, robot)
        name = robot.name
        self.q = np.asarray(log["q"], dtype=float)
        if self.q.shape[1] != robot.nq:
            raise ValueError(f"the log's q has {self.q.shape[1]} entries, robot '{name}' has nq = {robot.nq}: "
                             "wrong robot (pass the robot)")
        self.floor = np.asarray(log["floor_z"], dtype=float) if "floor_z" in log else np.zeros(self.q.shape[0])
        self.mujoco = mujoco
        self.sim = MujocoSim(robot)
        m = self.sim.model
        if camera and mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            cams = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_CAMERA, c) for c in range(m.ncam)]
            raise ValueError(f"camera {camera!r} is not in robot '{name}' (cameras: {', '.join(cams) or 'none'})")
        w, h = int(size[0]), int(size[1])
        if w > m.vis.global_.offwidth or h > m.vis.global_.offheight:
            raise ValueError(f"frame size {w}x{h} exceeds the model's offscreen buffer "
                             f"{m.vis.global_.offwidth}x{m.vis.global_.offheight} (visual/global offwidth, offheight)")
        self.renderer = FrameRenderer(m, w, h, camera=camera)

    def frame(self, i: int) -> np.ndarray:
        d = self.sim.data
        q = self.q[i]
        if not np.isfinite(q).all():
            raise ValueError(f"the logged q at tick {i} is not finite")
        self.sim.conv.q_pin_to_mj(q, d.qpos)
        d.qvel[:] = 0.0
        self.sim.set_floor(float(self.floor[i]) if np.isfinite(self.floor[i]) else 0.0)
        self.mujoco.mj_forward(self.sim.model, d)
        return self.renderer.render(d)

    def close(self):
        self.renderer.close()


def _phase_name(log: Mapping, i: int) -> str:
    if "phase" not in log:
        return ""
    pid = int(np.asarray(log["phase"])[i])
    names = [str(s) for s in np.atleast_1d(np.asarray(log["phase_names"]))] if "phase_names" in log else []
    return names[pid] if 0 <= pid < len(names) else f"phase {pid}"


def _ticks_for(t: np.ndarray, times) -> list[int]:
    """Nearest tick of each time."""
    out = []
    for x in times:
        j = int(np.clip(np.searchsorted(t, x), 0, t.size - 1))
        if j > 0 and abs(t[j - 1] - x) <= abs(t[j] - x):
            j -= 1
        out.append(j)
    return out


def render_snapshots(log: Mapping, path: str | os.PathLike, robot=None,
                     times: Sequence[float] | None = None, camera: str = "side",
                     size: tuple[int, int] = (320, 400), ncols: int | None = None,
                     title: str | None = None) -> Path:
    """A sheet of rendered frames of the run (the paper's Fig. 6); writes a PNG, returns its path.

    ``times`` (s; default ``snapshot_times(log)``) are snapped to the nearest tick. Each
    frame shows the logged ``q`` and ``floor_z`` from ``camera`` at ``size`` = (width,
    height) pixels, titled with t, the phase name and the event it shows. The robot is
    ``robot`` (a Robot or a bundled robot's name), else the run folder's scene.xml, else
    the bundled robot ``log.config["robot"]`` names. ``ncols`` defaults to
    one row up to 5 frames, else two rows.
    """
    from matplotlib.figure import Figure

    t = np.asarray(log["t"], dtype=float)
    if t.size == 0:
        raise ValueError("render_snapshots: the log has no ticks")
    labels: dict[int, str] = {}
    if times is None:
        ticks, labels = jump_snapshot_ticks(log)
    else:
        ticks = _ticks_for(t, times)
        _, labels = jump_snapshot_ticks(log, n=len(_EVENT_PRIORITY) + 2)
    if not ticks:
        raise ValueError("render_snapshots: no instants to render")
    rep = _Replay(log, robot, camera, size)
    try:
        frames = [rep.frame(i) for i in ticks]
    finally:
        rep.close()
    k = len(frames)
    ncols = int(ncols) if ncols else (k if k <= 5 else math.ceil(k / 2))
    nrows = math.ceil(k / ncols)
    dpi = 100
    w, h = size
    fig = Figure(figsize=(ncols * w / dpi * 1.04, nrows * (h / dpi + 0.45) + (0.35 if title else 0.0)), dpi=dpi,
                 layout="constrained")
    fig.get_layout_engine().set(w_pad=0.03, h_pad=0.08)
    axes = np.atleast_1d(fig.subplots(nrows, ncols)).ravel()
    for ax in axes:
        ax.set_axis_off()
    for ax, i, img in zip(axes, ticks, frames):
        ax.imshow(img)
        sub = _phase_name(log, i)
        if labels.get(i):
            sub += f" ({labels[i]})"
        ax.set_title(f"t = {t[i]:.3f} s\n{sub}", fontsize=9)
    if title:
        fig.suptitle(title)
    path = Path(path)
    ensure_dir(path.parent, what="snapshot sheet")
    save_figure_atomic(fig, path, dpi)
    fig.clear()
    return path


def _overlay(img: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    im = Image.fromarray(img)
    d = ImageDraw.Draw(im)
    x, y = 6, 5
    d.rectangle(d.textbbox((x, y), text), fill=(255, 255, 255))
    d.text((x, y), text, fill=(0, 0, 0))
    return np.asarray(im)


def render_video(log: Mapping, path: str | os.PathLike, fps: int = 50, camera: str = "side",
                 size: tuple[int, int] = (480, 360), robot=None,
                 overlay: bool = True, progress: bool = True) -> Path:
    """Replay the log as an MP4 (H.264) in real time; writes ``path``, returns it.

    One frame every 1/fps s of simulation time (the nearest tick), from the first to the
    last tick, at ``size`` = (width, height) pixels (rounded down to even numbers, as
    H.264 needs). ``overlay`` writes t and the phase name in the corner. Progress goes to
    stderr. Needs imageio and imageio-ffmpeg (which ships an ffmpeg binary).
    """
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (imageio's ffmpeg plugin needs it)
    except ImportError as exc:
        raise RuntimeError(f"render_video needs imageio and imageio-ffmpeg ({exc}); "
                           "install them: pip install imageio imageio-ffmpeg") from exc
    fps = int(fps)
    if fps <= 0:
        raise ValueError(f"render_video: fps must be > 0, got {fps}")
    t = np.asarray(log["t"], dtype=float)
    if t.size == 0:
        raise ValueError("render_video: the log has no ticks")
    w, h = (int(size[0]) // 2) * 2, (int(size[1]) // 2) * 2
    if w < 2 or h < 2:
        raise ValueError(f"render_video: frame size {size} too small")
    nf = int(math.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    ticks = _ticks_for(t, t[0] + np.arange(nf) / fps)
    path = Path(path)
    ensure_dir(path.parent, what="video")
    rep = _Replay(log, robot, camera, (w, h))
    tty = sys.stderr.isatty()
    step = max(1, nf // 10)
    t0 = time.perf_counter()
    try:
        with atomic_path(path) as tmp:  # a fresh file of ours: ffmpeg writes nothing through a symlink
            writer = imageio.get_writer(tmp, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                                        pixelformat="yuv420p", macro_block_size=2, quality=7,
                                        ffmpeg_log_level="error")
            try:
                for k, i in enumerate(ticks):
                    img = rep.frame(i)
                    if overlay:
                        img = _overlay(img, f"t = {t[i]:.3f} s  {_phase_name(log, i)}")
                    writer.append_data(img)
                    if progress and (tty or k % step == 0 or k == nf - 1):
                        el = time.perf_counter() - t0
                        msg = f"render_video: frame {k + 1}/{nf} ({el:.1f} s)"
                        sys.stderr.write(("\r" + msg) if tty else (msg + "\n"))
                        sys.stderr.flush()
            finally:
                writer.close()
    finally:
        rep.close()
        if progress and tty:
            sys.stderr.write("\n")
    return path
