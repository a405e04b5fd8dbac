"""The overlays of the viewer and the video (simulation/overlays.py): the footsteps drawn
are where the walk's commands put the feet down, the support polygon is the loaded sole
plates' hull, and the markers go into a MuJoCo scene."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from helpers import forward_command
from shortcycle.generation.generator import PatternGenerator
from shortcycle.robot.robot_file import JVRC1
from shortcycle.simulation.overlays import draw_markers, next_landings, overlay_markers, support_polygon
from shortcycle.simulation.scene import build_scene


@pytest.fixture(scope="module")
def pattern(table):
    gen = PatternGenerator(table=table)
    gen.submit(forward_command(2))  # left to (0.2, 0.095), right to (0.4, -0.095), left closes
    segments = [gen.cycle() for _ in range(250)]
    from shortcycle.generation.pattern import Pattern

    p = Pattern(gen.robot.joint_names)
    for s in segments:
        p.append(s)
    return p.columns()


def _sim(t: np.ndarray, fz_left: float, fz_right: float, push=(0.0, 0.0, 0.0)) -> dict:
    n = t.shape[0]
    return {
        "t": t,
        "zmp_meas_x": np.full(n, 0.05),
        "zmp_meas_y": np.full(n, 0.0),
        "fz_left": np.full(n, fz_left),
        "fz_right": np.full(n, fz_right),
        "push_fx": np.full(n, push[0]),
        "push_fy": np.full(n, push[1]),
        "push_fz": np.full(n, push[2]),
        "base_x": np.zeros(n),
        "base_y": np.zeros(n),
        "base_z": np.full(n, 0.82),
    }


def test_the_footsteps_drawn_are_the_commanded_landings(pattern) -> None:
    """At 2.0 s the left foot is in the air on its way to (0.2, 0.095): its footstep is
    drawn there, the right one where it stands; at 2.8 s the right foot swings to
    (0.4, -0.095)."""
    sim = _sim(np.array([0.0, 5.0]), 300.0, 300.0)
    half = JVRC1.sole_half_size
    for t, left, right in ((2.0, (0.2, 0.095), (0.0, -0.095)), (2.8, (0.2, 0.095), (0.4, -0.095))):
        steps = {m.label: m for m in overlay_markers(pattern, sim, t, half) if m.kind == "box"}
        np.testing.assert_allclose(steps["footstep left"].at[:2], left, atol=1e-9)
        np.testing.assert_allclose(steps["footstep right"].at[:2], right, atol=1e-9)
        assert steps["footstep left"].size[:2] == half
    assert set(next_landings(pattern, len(pattern["t"]) - 1)) == {"lfoot", "rfoot"}


def test_the_support_polygon_is_the_hull_of_the_loaded_soles(pattern) -> None:
    hx, hy = JVRC1.sole_half_size
    i = 0  # standing, feet 0.19 m apart
    both = support_polygon(pattern, _sim(np.zeros(1), 300.0, 300.0), i, 0, (hx, hy))
    one = support_polygon(pattern, _sim(np.zeros(1), 0.0, 600.0), i, 0, (hx, hy))
    assert support_polygon(pattern, _sim(np.zeros(1), 5.0, 10.0), i, 0, (hx, hy)) == []

    def area(poly):
        x, y = np.array(poly).T
        return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))  # > 0: counter-clockwise

    spacing = float(pattern["lfoot_y"][i] - pattern["rfoot_y"][i])
    assert area(one) == pytest.approx(4 * hx * hy) and len(one) == 4
    assert area(both) == pytest.approx(2 * hx * (spacing + 2 * hy)) and len(both) == 4


def test_the_markers_go_into_a_mujoco_scene(pattern) -> None:
    sim = _sim(np.array([0.0, 5.0]), 300.0, 300.0, push=(-240.0, 0.0, 0.0))
    markers = overlay_markers(pattern, sim, 1.0, JVRC1.sole_half_size)
    kinds = sorted(m.label for m in markers if m.kind != "line")
    assert kinds == [
        "com projection",
        "footstep left",
        "footstep right",
        "push",
        "zmp measured",
        "zmp reference",
    ]
    push = next(m for m in markers if m.kind == "arrow")
    # along the force (-x), ending at the torso, 1 m per 400 N
    assert push.to is not None and push.to[0] - push.at[0] == pytest.approx(-240.0 / 400.0)
    model = build_scene(JVRC1)
    scene = mujoco.MjvScene(model, maxgeom=200)
    before = scene.ngeom
    draw_markers(scene, markers)
    assert scene.ngeom == before + len(markers)


def test_the_live_markers_show_the_next_steps_and_where_they_were_commanded(table) -> None:
    """Mid-swing of the first step (2.0 s) of the two steps of the walk: its landing is drawn
    at (0.2, 0.095), the right foot's next step at (0.4, -0.095); no outline while the
    commanded landing is where it goes, four edges around it where it is not."""
    from shortcycle.simulation.backend import Observation
    from shortcycle.simulation.overlays import live_markers

    gen = PatternGenerator(table=table)
    gen.submit(forward_command(2))
    for _ in range(100):
        segment = gen.cycle()
    force = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 600.0]])  # on the right foot
    zeros = np.zeros((2, 3))
    obs = Observation(
        2.0,
        np.zeros(3),
        np.array([1.0, 0, 0, 0]),
        np.zeros(44),
        np.zeros(44),
        force,
        zeros,
        zeros,
        np.zeros(3),
        np.zeros(3),
        force,
        zeros,
    )
    half = JVRC1.sole_half_size
    markers = live_markers(gen, segment, obs, np.zeros(3), half)
    steps = {m.label: m for m in markers if m.kind == "box"}
    np.testing.assert_allclose(steps["footstep left"].at[:2], (0.2, 0.095), atol=1e-9)
    np.testing.assert_allclose(steps["footstep right"].at[:2], (0.4, -0.095), atol=1e-9)
    assert not any(m.label.startswith("commanded") for m in markers)
    support = [m for m in markers if m.label == "support"]
    assert len(support) == 4  # one sole loaded: its rectangle
    measured = next(m for m in markers if m.label == "zmp measured")
    np.testing.assert_allclose(
        measured.at[:2], segment.feet[0, 1, :2], atol=1e-9
    )  # no torque: the sole centre
    assert segment.landings is not None
    elsewhere = dataclasses.replace(segment, landings=segment.landings + np.array([0.05, 0.0, 0.0]))
    moved = live_markers(gen, elsewhere, obs, np.zeros(3), half)
    outline = [m for m in moved if m.label.startswith("commanded")]
    assert len(outline) == 8  # both next steps, four edges each
    xs = [m.at[0] for m in outline if m.label == "commanded left"]
    assert min(xs) == pytest.approx(0.25 - half[0]) and max(xs) == pytest.approx(0.25 + half[0])


def test_the_video_outlines_a_landing_commanded_elsewhere_where_pattern_csv_puts_it(table) -> None:
    """Mid-swing (1.9 s) the left landing is asked 0.6 m ahead, outside the landing region:
    the foot goes down where the region lets it (the filled plate, ``lfoot_x/y`` of the
    pattern at touch-down), and the landing asked for is outlined (the submitted pose, as
    ``lfoot_cmd_x/y`` carries it) until the foot is down."""
    from shortcycle.footsteps.commands import FootstepCommand
    from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
    from shortcycle.generation.pattern import Pattern

    gen = PatternGenerator(table=table)
    gen.submit(forward_command(2))
    p = Pattern(gen.robot.joint_names)
    for k in range(250):
        if k == 95:
            gen.submit(FootstepCommand((Footstep(Side.LEFT, Pose2D(0.6, 0.095, 0.0), 0.8, 0.1),)))
        p.append(gen.cycle())
    cols = p.columns()
    sim = _sim(np.array([0.0, 5.0]), 300.0, 300.0)
    half = JVRC1.sole_half_size
    markers = overlay_markers(cols, sim, 2.2, half)
    landed = next_landings(cols, int(np.searchsorted(cols["t"], 2.2 + 1e-9)) - 1)["lfoot"]
    assert landed[0] < 0.5  # held inside the region
    outline = [m for m in markers if m.label == "commanded left"]
    assert len(outline) == 4
    xs, ys = [m.at[0] for m in outline], [m.at[1] for m in outline]
    assert min(xs) == pytest.approx(0.6 - half[0]) and max(xs) == pytest.approx(0.6 + half[0])
    assert min(ys) == pytest.approx(0.095 - half[1]) and max(ys) == pytest.approx(0.095 + half[1])
    plate = next(m for m in markers if m.label == "footstep left")
    np.testing.assert_allclose(plate.at[:2], landed[:2], atol=1e-12)
    down = float(cols["t"][np.flatnonzero(np.asarray(cols["lfoot_z"]) <= 1e-6)[-1]]) - 0.1
    assert not any(m.label.startswith("commanded") for m in overlay_markers(cols, sim, down, half))


def test_the_video_sees_through_the_feet_to_the_markers_under_the_soles() -> None:
    """The ZMP and CoM markers lie under the soles: in the video the feet and sole plates
    are drawn translucent, every other geom as it was; a simulated model is untouched."""
    from shortcycle.footsteps.footstep import Side
    from shortcycle.simulation.scene import FOOT_ALPHA, SOLE_BODY, see_through_feet

    model = build_scene(JVRC1, visual_meshes=JVRC1.meshes_root)
    before, materials = model.geom_rgba.copy(), model.mat_rgba.copy()
    see_through_feet(model)
    assert np.array_equal(model.mat_rgba, materials)  # a material may be shared: left alone
    changed = np.flatnonzero(model.geom_rgba[:, 3] != before[:, 3])
    bodies = {model.body(model.geom_bodyid[g]).name for g in changed}
    feet = {model.body(model.body_parentid[model.body(SOLE_BODY[s]).id]).name for s in Side}
    assert bodies == set(SOLE_BODY.values()) | feet  # the plates and the feet' meshes, nothing else
    assert np.all(model.geom_rgba[changed, 3] == FOOT_ALPHA)
    assert np.array_equal(model.geom_rgba[:, :3], before[:, :3])
    fresh = build_scene(JVRC1, visual_meshes=JVRC1.meshes_root)  # a model of its own each time
    assert np.array_equal(fresh.geom_rgba, before)
