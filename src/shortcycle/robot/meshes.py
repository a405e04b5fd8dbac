"""The meshes a robot's URDF names, and where they are under the robot file's ``meshes``
folder (a ``package://NAME/rest`` file name stands for ``rest`` under that folder)."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET


def mesh_path(filename: str, root: str) -> str | None:
    """Where a URDF mesh ``package://NAME/rest`` is: ``root/rest`` (``root`` stands for the
    package), else ``root/<file name>``; None if neither exists."""
    rest = filename.split("://", 1)[1].split("/", 1)[-1] if "://" in filename else filename
    for path in (os.path.join(root, rest), os.path.join(root, os.path.basename(filename))):
        if os.path.isfile(path):
            return path
    return None


def visual_meshes(urdf_path: str) -> list[str]:
    """The file names of the URDF's visual meshes, in the file's order."""
    root = ET.parse(urdf_path).getroot()
    names = []
    for visual in root.iter("visual"):
        mesh = visual.find("geometry/mesh")
        if mesh is not None:
            names.append(mesh.get("filename", ""))
    return names


def missing_meshes(urdf_path: str, root: str) -> tuple[list[str], int]:
    """The visual meshes of the URDF not found under ``root``, and how many it names."""
    names = visual_meshes(urdf_path)
    return [name for name in names if mesh_path(name, root) is None], len(names)
