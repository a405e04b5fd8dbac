"""What the viewer and the video draw over the robot: the next footsteps, the reference and
measured ZMP, the CoM's ground projection, the support polygon and the push.

:func:`overlay_markers` computes the markers of one instant from the logs (``pattern.csv``
and ``sim.csv`` columns, world frame, SI units), as plain values; :func:`draw_markers`
adds them to a MuJoCo scene (the viewer's ``user_scn``, or the renderer's scene of a
video frame). Footsteps are the sole plates where the pattern puts each foot down next
(the landing the adjustment settled on, as ``pattern.csv`` has it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: A sole lower than this is on the floor [m].
ON_FLOOR = 1e-6
#: A sole carrying more than this is loaded [N] (as the measured ZMP counts it).
LOADED = 20.0
#: Colours (r, g, b, a).
FOOTSTEP = (0.1, 0.6, 1.0, 0.45)
ZMP_REFERENCE = (0.0, 0.0, 0.0, 1.0)
ZMP_MEASURED = (0.9, 0.1, 0.1, 1.0)
COM = (1.0, 0.8, 0.0, 1.0)
SUPPORT = (0.1, 0.8, 0.2, 1.0)
PUSH = (1.0, 0.3, 0.0, 1.0)
#: Newtons per metre of push arrow.
PUSH_SCALE = 400.0


@dataclass(frozen=True)
class Marker:
    """One thing to draw.

    Attributes:
        kind: "box" (a footstep: ``at`` its centre, ``size`` half sizes, ``yaw``), "sphere"
            (``at``, ``size[0]`` its radius), "line" or "arrow" (from ``at`` to ``to``).
        at: Position [m], world frame, shape (3,).
        size: Half sizes or radius [m], shape (3,).
        rgba: Colour.
        yaw: Rotation about z [rad] (boxes).
        to: End point of a line or arrow [m], shape (3,).
        label: What it is ("footstep left", "zmp reference", ...).
    """

    kind: str
    at: tuple[float, float, float]
    size: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    yaw: float = 0.0
    to: tuple[float, float, float] | None = None
    label: str = ""


def next_landings(pattern: dict[str, Array], i: int) -> dict[str, tuple[float, float, float]]:
    """Per foot ("lfoot", "rfoot"), where it is down next from sample ``i`` of the pattern:
    its pose now if it is on the floor, else at the first sample it is down again (x, y, yaw)
    [m, rad]; a foot still in the air at the pattern's end is left out."""
    out = {}
    for foot in ("lfoot", "rfoot"):
        z = np.asarray(pattern[f"{foot}_z"])
        down = np.flatnonzero(z[i:] <= ON_FLOOR)
        if down.size:
            k = i + int(down[0])
            out[foot] = (
                float(pattern[f"{foot}_x"][k]),
                float(pattern[f"{foot}_y"][k]),
                float(pattern[f"{foot}_yaw"][k]),
            )
    return out


def overlay_markers(
    pattern: dict[str, Array],
    sim: dict[str, Array],
    t: float,
    sole_half_size: tuple[float, float],
    push_height: float = 0.22,
) -> list[Marker]:
    """The markers at time ``t`` [s]: from the pattern sample at or before ``t`` and the
    sim row at or before ``t``."""
    tp, ts = np.asarray(pattern["t"]), np.asarray(sim["t"])
    i = max(0, int(np.searchsorted(tp, t + 1e-9)) - 1)
    j = max(0, int(np.searchsorted(ts, t + 1e-9)) - 1)
    hx, hy = sole_half_size
    markers = []
    landings = next_landings(pattern, i)
    for foot, (x, y, yaw) in landings.items():
        side = "left" if foot == "lfoot" else "right"
        markers.append(Marker("box", (x, y, 0.001), (hx, hy, 0.001), FOOTSTEP, yaw, label=f"footstep {side}"))
    zr = (float(pattern["zmp_gen_x"][i]), float(pattern["zmp_gen_y"][i]), 0.002)
    markers.append(Marker("sphere", zr, (0.012, 0.0, 0.0), ZMP_REFERENCE, label="zmp reference"))
    zm = (float(sim["zmp_meas_x"][j]), float(sim["zmp_meas_y"][j]))
    if all(math.isfinite(v) for v in zm):
        markers.append(Marker("sphere", (*zm, 0.003), (0.010, 0.0, 0.0), ZMP_MEASURED, label="zmp measured"))
    com = (float(pattern["com_x"][i]), float(pattern["com_y"][i]), 0.002)
    markers.append(Marker("sphere", com, (0.015, 0.0, 0.0), COM, label="com projection"))
    corners = support_polygon(pattern, sim, i, j, sole_half_size)
    for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
        markers.append(
            Marker(
                "line", (a[0], a[1], 0.002), (0.0, 0.0, 0.0), SUPPORT, to=(b[0], b[1], 0.002), label="support"
            )
        )
    push = np.array([float(sim[f"push_f{a}"][j]) for a in "xyz"])
    if np.any(push):
        top = (float(sim["base_x"][j]), float(sim["base_y"][j]), float(sim["base_z"][j]) + push_height)
        start = tuple(float(v) for v in np.asarray(top) - push / PUSH_SCALE)
        markers.append(Marker("arrow", start, (0.0, 0.0, 0.0), PUSH, to=top, label="push"))  # type: ignore[arg-type]
    return markers


def support_polygon(
    pattern: dict[str, Array], sim: dict[str, Array], i: int, j: int, sole_half_size: tuple[float, float]
) -> list[tuple[float, float]]:
    """The convex hull (x, y) [m] of the sole plates loaded at sim row ``j`` (more than 20 N),
    placed where the pattern sample ``i`` has them, counter-clockwise."""
    poses = [
        tuple(float(pattern[f"{foot}_{a}"][i]) for a in ("x", "y", "yaw"))
        for foot, side in (("lfoot", "left"), ("rfoot", "right"))
        if float(sim[f"fz_{side}"][j]) > LOADED
    ]
    return soles_hull(poses, sole_half_size)  # type: ignore[arg-type]


def soles_hull(
    poses: list[tuple[float, float, float]], sole_half_size: tuple[float, float]
) -> list[tuple[float, float]]:
    """The convex hull (x, y) [m] of sole plates at ``poses`` (x, y, yaw), counter-clockwise."""
    hx, hy = sole_half_size
    points = []
    for x, y, yaw in poses:
        c, s = math.cos(yaw), math.sin(yaw)
        for dx, dy in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)):
            points.append((x + c * dx - s * dy, y + s * dx + c * dy))
    return _hull(points)


def live_markers(
    gen: Any,
    segment: Any,
    observation: Any,
    push: Array,
    sole_half_size: tuple[float, float],
    push_height: float = 0.22,
) -> list[Marker]:
    """The markers of a running walk (the viewer's): the landings of the next step of each
    foot in the generator's timeline, adjusted (filled) and commanded (outlined, where the
    adjustment moved it), the segment's reference ZMP and CoM, the measured ZMP and the
    support polygon as the controller places them (on the planned feet), the push."""
    from shortcycle.feedback.zmp import LOADED, zmp_on_planned_feet
    from shortcycle.footsteps.footstep import Side
    from shortcycle.footsteps.step import Step

    hx, hy = sole_half_size
    markers = []
    references = gen.last_references
    items = () if references is None else references.items
    feet = np.asarray(segment.feet[0])  # (2, 4): x, y, z, yaw
    planned = feet[:, [0, 1, 3]]
    t = float(segment.t[0])
    for k, side in enumerate(Side):
        step = next((s for s in items if isinstance(s, Step) and s.swing_side is side and s.t_land > t), None)
        pose = (
            (planned[k, 0], planned[k, 1], planned[k, 2])
            if step is None
            else (step.target.x, step.target.y, step.target.yaw)
        )
        markers.append(
            Marker(
                "box",
                (pose[0], pose[1], 0.001),
                (hx, hy, 0.001),
                FOOTSTEP,
                pose[2],
                label=f"footstep {side.value}",
            )
        )
        if step is not None:
            asked = gen.commanded_landing(step)
            if math.hypot(asked.x - pose[0], asked.y - pose[1]) > 1e-3:
                corners = soles_hull([(asked.x, asked.y, asked.yaw)], sole_half_size)
                for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
                    edge = Marker(
                        "line", (a[0], a[1], 0.002), (0.0, 0.0, 0.0), FOOTSTEP, to=(b[0], b[1], 0.002)
                    )
                    markers.append(replace(edge, label=f"commanded {side.value}"))
    if segment.zmp_gen is not None:
        zr = segment.zmp_gen[0]
        markers.append(
            Marker(
                "sphere",
                (float(zr[0]), float(zr[1]), 0.002),
                (0.012, 0.0, 0.0),
                ZMP_REFERENCE,
                label="zmp reference",
            )
        )
    zm = zmp_on_planned_feet(observation.sole_force_local, observation.sole_torque_local, planned)
    if np.all(np.isfinite(zm)):
        markers.append(
            Marker(
                "sphere",
                (float(zm[0]), float(zm[1]), 0.003),
                (0.010, 0.0, 0.0),
                ZMP_MEASURED,
                label="zmp measured",
            )
        )
    com = segment.com[0]
    markers.append(
        Marker(
            "sphere", (float(com[0]), float(com[1]), 0.002), (0.015, 0.0, 0.0), COM, label="com projection"
        )
    )
    loaded = [tuple(planned[k]) for k in range(2) if observation.sole_force_local[k, 2] > LOADED]
    corners = soles_hull(loaded, sole_half_size)
    for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
        edge = Marker("line", (a[0], a[1], 0.002), (0.0, 0.0, 0.0), SUPPORT, to=(b[0], b[1], 0.002))
        markers.append(replace(edge, label="support"))
    if np.any(push):
        top = np.asarray(observation.base_position) + np.array([0.0, 0.0, push_height])
        start = top - np.asarray(push) / PUSH_SCALE
        markers.append(
            Marker(
                "arrow", tuple(start.tolist()), (0.0, 0.0, 0.0), PUSH, to=tuple(top.tolist()), label="push"
            )
        )
    return markers


def _hull(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Convex hull, counter-clockwise (Andrew's monotone chain)."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def draw_markers(scene: object, markers: list[Marker]) -> None:
    """Add ``markers`` to a MuJoCo scene (``MjvScene``) after its geoms, as far as it has room."""
    import mujoco

    assert isinstance(scene, mujoco.MjvScene)
    for m in markers:
        if scene.ngeom >= scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        rgba = np.array(m.rgba, dtype=np.float32)
        if m.kind in ("line", "arrow"):
            assert m.to is not None
            kind = mujoco.mjtGeom.mjGEOM_ARROW if m.kind == "arrow" else mujoco.mjtGeom.mjGEOM_LINE
            mujoco.mjv_initGeom(geom, kind, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba)
            width = 0.02 if m.kind == "arrow" else 3.0
            mujoco.mjv_connector(geom, kind, width, np.array(m.at), np.array(m.to))
        else:
            kind = mujoco.mjtGeom.mjGEOM_BOX if m.kind == "box" else mujoco.mjtGeom.mjGEOM_SPHERE
            c, s = math.cos(m.yaw), math.sin(m.yaw)
            mat = np.array([c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0])
            mujoco.mjv_initGeom(geom, kind, np.array(m.size), np.array(m.at), mat, rgba)
        scene.ngeom += 1
