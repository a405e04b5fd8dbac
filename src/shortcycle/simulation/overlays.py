"""What the viewer and the video draw over the robot: the next footsteps, the reference and
measured ZMP, the CoM's ground projection, the support polygon and the push.

:func:`overlay_markers` computes the markers of one instant from the logs (``pattern.csv``
and ``sim.csv`` columns, world frame, SI units), as plain values; :func:`draw_markers`
adds them to a MuJoCo scene (the viewer's ``user_scn``, or the renderer's scene of a
video frame). Footsteps are the sole plates where the pattern puts each foot down next
(the landing the adjustment settled on, as ``pattern.csv`` has it); where the landing of a
foot in the air was commanded elsewhere (``<foot>_cmd_x/y/yaw``: the adjustment, the landing
region or the free-leg limits moved it), that commanded landing is outlined.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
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
#: A commanded landing farther than this from where the foot goes down is outlined [m].
MOVED = 1e-3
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
    markers = []
    for foot, (x, y, yaw) in next_landings(pattern, i).items():
        side = "left" if foot == "lfoot" else "right"
        markers.append(_footstep(x, y, yaw, sole_half_size, f"footstep {side}"))
        if f"{foot}_cmd_x" in pattern and float(pattern[f"{foot}_z"][i]) > ON_FLOOR:
            asked = tuple(float(pattern[f"{foot}_cmd_{a}"][i]) for a in ("x", "y", "yaw"))
            markers += _commanded(asked, (x, y), sole_half_size, side)
    top = (float(sim["base_x"][j]), float(sim["base_y"][j]), float(sim["base_z"][j]) + push_height)
    return markers + _instant_markers(
        (float(pattern["zmp_gen_x"][i]), float(pattern["zmp_gen_y"][i])),
        (float(sim["zmp_meas_x"][j]), float(sim["zmp_meas_y"][j])),
        (float(pattern["com_x"][i]), float(pattern["com_y"][i])),
        support_polygon(pattern, sim, i, j, sole_half_size),
        np.array([float(sim[f"push_f{a}"][j]) for a in "xyz"]),
        top,
    )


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
    from shortcycle.feedback.zmp import LOADED, zmp_on_feet
    from shortcycle.footsteps.footstep import Side
    from shortcycle.references.timeline import next_step

    markers = []
    references = gen.last_references
    items = () if references is None else references.items
    planned = np.asarray(segment.feet[0])[:, [0, 1, 3]]  # x, y, yaw of each sole
    t = float(segment.t[0])
    for k, side in enumerate(Side):
        step = next_step(items, side, t)
        if step is None:
            x, y, yaw = planned[k]
            markers.append(_footstep(x, y, yaw, sole_half_size, f"footstep {side.value}"))
            continue
        target = step.target
        markers.append(_footstep(target.x, target.y, target.yaw, sole_half_size, f"footstep {side.value}"))
        asked = tuple(float(v) for v in segment.landings[0, k])
        markers += _commanded(asked, (target.x, target.y), sole_half_size, side.value)
    zmp = zmp_on_feet(observation.sole_force_local, observation.sole_torque_local, planned)
    loaded = [tuple(planned[k]) for k in range(2) if observation.sole_force_local[k, 2] > LOADED]
    base = np.asarray(observation.base_position)
    return markers + _instant_markers(
        None if segment.zmp_gen is None else (float(segment.zmp_gen[0, 0]), float(segment.zmp_gen[0, 1])),
        (float(zmp[0]), float(zmp[1])),
        (float(segment.com[0, 0]), float(segment.com[0, 1])),
        soles_hull(loaded, sole_half_size),
        np.asarray(push, dtype=float),
        (float(base[0]), float(base[1]), float(base[2]) + push_height),
    )


def _commanded(
    asked: tuple[float, ...], landing: tuple[float, float], half: tuple[float, float], side: str
) -> list[Marker]:
    """The outline of the sole at the commanded landing ``asked`` (x, y, yaw) [m, rad] if it is
    more than :data:`MOVED` from where the foot goes down, ``landing`` (x, y) [m]."""
    x, y, yaw = asked
    if math.hypot(x - landing[0], y - landing[1]) <= MOVED:
        return []
    return _polygon(soles_hull([(x, y, yaw)], half), FOOTSTEP, f"commanded {side}")


def _footstep(x: float, y: float, yaw: float, half: tuple[float, float], label: str) -> Marker:
    """A sole plate on the floor at (x, y, yaw) [m, rad]."""
    return Marker(
        "box", (float(x), float(y), 0.001), (half[0], half[1], 0.001), FOOTSTEP, float(yaw), label=label
    )


def _polygon(
    corners: list[tuple[float, float]], rgba: tuple[float, float, float, float], label: str
) -> list[Marker]:
    """The closed outline through ``corners`` (x, y) [m], just above the floor."""
    return [
        Marker("line", (a[0], a[1], 0.002), (0.0, 0.0, 0.0), rgba, to=(b[0], b[1], 0.002), label=label)
        for a, b in zip(corners, corners[1:] + corners[:1], strict=True)
    ]


def _instant_markers(
    zmp_reference: tuple[float, float] | None,
    zmp_measured: tuple[float, float],
    com: tuple[float, float],
    support: list[tuple[float, float]],
    push: Array,
    torso: tuple[float, float, float],
) -> list[Marker]:
    """What both overlays draw of one instant: the reference and the measured ZMP (if
    finite), the CoM's ground projection, the support polygon and the push (an arrow along
    the force ending at ``torso``, 1 m per :data:`PUSH_SCALE` N) [m, N]."""
    markers = []
    if zmp_reference is not None:
        markers.append(
            Marker("sphere", (*zmp_reference, 0.002), (0.018, 0.0, 0.0), ZMP_REFERENCE, label="zmp reference")
        )
    if all(math.isfinite(v) for v in zmp_measured):
        markers.append(
            Marker("sphere", (*zmp_measured, 0.003), (0.014, 0.0, 0.0), ZMP_MEASURED, label="zmp measured")
        )
    markers.append(Marker("sphere", (*com, 0.002), (0.022, 0.0, 0.0), COM, label="com projection"))
    markers += _polygon(support, SUPPORT, "support")
    if np.any(push):
        start = np.asarray(torso) - push / PUSH_SCALE
        markers.append(
            Marker(
                "arrow",
                (float(start[0]), float(start[1]), float(start[2])),
                (0.0, 0.0, 0.0),
                PUSH,
                to=torso,
                label="push",
            )
        )
    return markers


def _hull(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Convex hull of ``points``, counter-clockwise (scipy's); fewer than three points as
    they are."""
    if len(set(points)) < 3:
        return sorted(set(points))
    from scipy.spatial import ConvexHull

    array = np.asarray(points)
    return [(float(array[k, 0]), float(array[k, 1])) for k in ConvexHull(array).vertices]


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
