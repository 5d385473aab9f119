"""``viip robot FILE``: what viip sees of a robot; ``viip robot init FILE``: write its profile."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import BadInput
from .checks import check_out_file, load_robot_option


def _describe(robot) -> list[str]:
    prof = robot.profile
    sc = robot.scene
    lines = [f"robot {robot.name}: {robot.source}",
             f"  scene: {sc.summary()}" if sc is not None else "  scene: none",
             f"  mass {robot.mass:.3f} kg, {robot.n_joints} joints, gravity {robot.gravity:g} m/s^2"]
    for side in ("left", "right"):
        names = [robot.joint_names[j] for j in robot.leg_joints[side]]
        lines.append(f"  {side} leg: {', '.join(names)}")
    upper = [robot.joint_names[j] for j in robot.upper_joints]
    lines.append(f"  upper body: {len(upper)} joints" + (f" ({', '.join(upper[:6])}{', ...' if len(upper) > 6 else ''})"
                                                        if upper else ""))
    for side in ("left", "right"):
        half = sc.sole_half_extents[side] if sc is not None else robot.sole_half_extents
        lines.append(f"  {side} foot: frame {robot.foot_frames[side]!r}, sole box {2e3 * half[0]:.1f} x "
                     f"{2e3 * half[1]:.1f} mm, ankle F/T at {robot.sensor_frames[side]!r}")
    lines.append(f"  seed posture: {robot.seed_name} ({robot.seeds[robot.seed_name][1]}); others: "
                 f"{', '.join(n for n in robot.seeds if n != robot.seed_name) or 'none'}")
    lines.append(f"  standing COG height {prof.standing_height:.4f} m (scale {prof.scale:.3f} of hoap1's 0.22 m)")
    legs = np.concatenate([robot.leg_joints[s] for s in ("left", "right")])
    lim = ", ".join(f"{robot.joint_names[j]} {robot.torque_limit[j]:g} N m / {robot.velocity_limit[j]:g} rad/s"
                    for j in robot.leg_joints["left"])
    lines.append(f"  left leg limits: {lim}")
    lines.append(f"  leg torque limits {robot.torque_limit[legs].min():g} to {robot.torque_limit[legs].max():g} N m")
    J = prof.jump
    lines.append(f"  jump (scaled): lift-off {J['liftoff_height']:.3f} m, stoop {J['stoop_depth']:.3f} m, "
                 f"height {J['jump_height']:.3f} m; step: height {prof.step['height']:.3f} m, stance "
                 f"{prof.step['stance']:.3f} m, increment {prof.step['increment']:.4f} m")
    return lines


def cmd_robot(args):
    words = list(args.words)
    init = words[:1] == ["init"]
    if init:
        words = words[1:]
    if len(words) != 1:
        raise BadInput(f"robot: got {' '.join(args.words)!r}; must be 'viip robot FILE' or 'viip robot init FILE'")
    args.robot = words[0]
    args.physics_dt = None
    args.physics = "model"
    out = None
    if init:
        out = Path(args.out) if args.out is not None else Path(f"{Path(words[0]).stem}.viip.toml")
        check_out_file(out, "--out")
    robot = load_robot_option(args)
    for line in _describe(robot):
        print(line)
    if init:
        from ..files import atomic_write
        from ..model.profile import to_toml
        text = to_toml(robot.profile)
        atomic_write(out, lambda f: f.write(text), binary=False)
        print(f"wrote {out}: edit it and pass it back with --robot {out}")
    return 0
