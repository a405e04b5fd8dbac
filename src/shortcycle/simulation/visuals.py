"""Visual meshes for rendering: the URDF's ``.dae`` meshes converted with trimesh
(and pycollada) into MuJoCo meshes, as geoms that do not collide and weigh nothing."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Any

import mujoco
import numpy as np

from shortcycle.robot.description import RobotDescription
from shortcycle.robot.meshes import mesh_path

#: Colours of the URDF's materials (the file names them without values).
COLOURS = {"light_gray": (0.75, 0.75, 0.78, 1.0), "dark_gray": (0.3, 0.3, 0.33, 1.0)}
DEFAULT_COLOUR = (0.6, 0.6, 0.65, 1.0)


def _rpy_quaternion(rpy: list[float]) -> list[float]:
    r, p, y = (0.5 * a for a in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]  # w, x, y, z


def add_visual_meshes(spec: mujoco.MjSpec, description: RobotDescription, meshes_path: str) -> int:
    """Add the URDF's visual meshes to the bodies of ``spec``; returns how many were added."""
    import trimesh

    root = ET.parse(description.urdf_path).getroot()
    count = 0
    for link in root.findall("link"):
        body = spec.body(link.get("name", ""))
        if body is None:
            continue
        for visual in link.findall("visual"):
            mesh_element = visual.find("geometry/mesh")
            if mesh_element is None:
                continue
            path = mesh_path(mesh_element.get("filename", ""), meshes_path)
            if path is None:
                continue
            loaded: Any = trimesh.load(path, force="mesh")
            name = f"visual_{link.get('name')}_{count}"
            mesh = spec.add_mesh()
            mesh.name = name
            mesh.uservert = np.asarray(loaded.vertices, dtype=np.float32).ravel().tolist()
            mesh.userface = np.asarray(loaded.faces, dtype=np.int32).ravel().tolist()
            origin = visual.find("origin")
            geom = body.add_geom()
            geom.type = mujoco.mjtGeom.mjGEOM_MESH
            geom.meshname = name
            geom.contype = 0
            geom.conaffinity = 0
            geom.group = 1
            geom.mass = 0.0
            if origin is not None:
                geom.pos = [float(v) for v in origin.get("xyz", "0 0 0").split()]
                geom.quat = _rpy_quaternion([float(v) for v in origin.get("rpy", "0 0 0").split()])
            material = visual.find("material")
            geom.rgba = list(
                COLOURS.get(material.get("name", "") if material is not None else "", DEFAULT_COLOUR)
            )
            count += 1
    return count
