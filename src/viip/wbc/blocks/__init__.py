"""The constraint blocks of the whole-body resolution (Eq. (20), (24), (39)-(42)).

:func:`default_blocks` is the table every scheme may use, in stack order:

=================  ====  ===========================================================
name               rows  block
=================  ====  ===========================================================
foot_rel           6     :class:`SoleRelativeBlock`: the other sole relative to the support
cog                3     :class:`CogBlock`: Eq. (20), the COG at its SRV
attitude           3     :class:`AttitudeBlock`: the torso attitude (Eq. (39))
ang_mom            3     :class:`AngularMomentumBlock`: the centroidal angular momentum
upper_posture      nu    :class:`PostureBlock`: the joints off the legs (absent if nu = 0)
foot_left_base     6     :class:`SoleToBaseBlock`: the left sole relative to the base (air)
foot_right_base    6     :class:`SoleToBaseBlock`: the right sole relative to the base
=================  ====  ===========================================================
"""

from __future__ import annotations

from .aerial import SoleToBaseBlock
from .base import Block
from .contact import AngularMomentumBlock, AttitudeBlock, CogBlock, SoleRelativeBlock, rotation_error
from .posture import PostureBlock

__all__ = ["Block", "CogBlock", "SoleRelativeBlock", "AttitudeBlock", "AngularMomentumBlock", "PostureBlock",
           "SoleToBaseBlock", "default_blocks", "rotation_error"]


def default_blocks(robot, theta_ref) -> list[Block]:
    """The default block table of ``robot`` (the posture block reads ``theta_ref``)."""
    blocks = [SoleRelativeBlock(), CogBlock(), AttitudeBlock(), AngularMomentumBlock()]
    if len(robot.upper_joints):
        blocks.append(PostureBlock(robot.upper_joints, theta_ref))
    blocks += [SoleToBaseBlock("left"), SoleToBaseBlock("right")]
    return blocks
