"""A small biped with TALOS's leg structure (hip yaw-roll-pitch, knee, ankle pitch-roll; its
URDF's offsets), written as a URDF for the tests: no package needed."""

from __future__ import annotations

from pathlib import Path
from types import MappingProxyType

from shortcycle.footsteps.footstep import Side
from shortcycle.robot.description import RobotDescription

_LINK = """  <link name="{name}"><inertial><origin xyz="{com}"/><mass value="{mass}"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
"""
_JOINT = """  <joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>
    <origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>
    <limit lower="{lower}" upper="{upper}" effort="100" velocity="5"/></joint>
"""
#: (axis, origin in the parent, lower, upper) of leg joints 1..6, from hip to ankle.
_LEG = (
    ("0 0 1", "-0.02 {y} -0.27105", -0.35, 1.57),
    ("1 0 0", "0 0 0", -0.5236, 0.5236),
    ("0 1 0", "0 0 0", -2.095, 0.7),
    ("0 1 0", "0 0 -0.38", 0.0, 2.618),
    ("0 1 0", "0 0 -0.325", -1.309, 0.768),
    ("1 0 0", "0 0 0", -0.5236, 0.5236),
)


def write_talos_like(folder: Path, axes: tuple[str, ...] | None = None) -> RobotDescription:
    """Write the URDF into ``folder`` and return its description; ``axes`` (six "x y z"
    strings, hip to ankle) replace the leg's joint axes."""
    parts = ['<robot name="talos_like">\n', _LINK.format(name="base_link", com="0 0 0.1", mass=40.0)]
    parts.append(_LINK.format(name="torso", com="0 0 0.2", mass=20.0))
    torso = {"name": "torso_1_joint", "parent": "base_link", "child": "torso", "xyz": "0 0 0.1"}
    parts.append(_JOINT.format(**torso, axis="0 0 1", lower=-1, upper=1))
    for side, y in (("left", 0.085), ("right", -0.085)):
        parent = "base_link"
        for i, (axis, origin, lower, upper) in enumerate(_LEG, start=1):
            axis = axis if axes is None else axes[i - 1]
            child = f"leg_{side}_{i}_link"
            mass = 3.0 if i in (3, 4) else 1.0
            parts.append(_LINK.format(name=child, com="0 0 -0.1" if i in (3, 4) else "0 0 0", mass=mass))
            joint = {"name": f"leg_{side}_{i}_joint", "parent": parent, "child": child}
            parts.append(_JOINT.format(**joint, xyz=origin.format(y=y), axis=axis, lower=lower, upper=upper))
            parent = child
    parts.append("</robot>\n")
    path = folder / "talos_like.urdf"
    path.write_text("".join(parts))
    return RobotDescription(
        name="talos-like",
        urdf=str(path),
        base_frame="base_link",
        leg_joints=MappingProxyType(
            {side: tuple(f"leg_{side.value}_{i}_joint" for i in range(1, 7)) for side in Side}
        ),
        ankle_frames=MappingProxyType({side: f"leg_{side.value}_6_link" for side in Side}),
        sole_offset=(0.0, 0.0, -0.107),
        sole_half_size=(0.11, 0.067),
        hip_width=0.17,
        pelvis_height=1.0,
    )
