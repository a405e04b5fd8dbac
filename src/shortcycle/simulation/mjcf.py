"""Build the MuJoCo model of a robot from its URDF at run time (no copied model files).

MuJoCo's URDF importer is given a cleaned URDF: no meshes (MuJoCo cannot read
``.dae``), no empty ``base_link`` (so the pelvis is the root and gets a free
joint), static bodies kept (``fusestatic`` off, so frames and masses match
pinocchio's), and no equality constraints from the fingers' ``<mimic>`` tags
(pinocchio keeps those joints independent).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco

from shortcycle.exceptions import InputError
from shortcycle.robot.description import RobotDescription


def clean_urdf(description: RobotDescription) -> str:
    """The robot's URDF prepared for MuJoCo's importer, as a string."""
    tree = ET.parse(description.urdf_path)
    root = tree.getroot()
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    base = description.base_frame
    for joint in root.findall("joint"):
        child = joint.find("child")
        if child is not None and child.get("link") == base:
            parent = joint.find("parent")
            root.remove(joint)
            if parent is not None:
                for link in root.findall("link"):
                    if link.get("name") == parent.get("link"):
                        root.remove(link)
        for mimic in joint.findall("mimic"):
            joint.remove(mimic)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(
        extension, "compiler", {"fusestatic": "false", "discardvisual": "true", "strippath": "true"}
    )
    return ET.tostring(root, encoding="unicode")


def robot_spec(description: RobotDescription) -> mujoco.MjSpec:
    """MuJoCo spec of the robot with a free joint at its base body."""
    try:
        spec = mujoco.MjSpec.from_string(clean_urdf(description))
    except ValueError as exc:  # what the importer found wrong, in one line
        raise InputError("robot.urdf", f"MuJoCo cannot import it: {exc}") from None
    body = spec.body(description.base_frame)
    if body is None:
        raise InputError("robot.base_frame", f"{description.base_frame!r} is not a body of the MuJoCo model")
    body.add_freejoint()
    for equality in list(spec.equalities):
        spec.delete(equality)
    return spec
