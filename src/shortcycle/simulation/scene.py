"""The simulated scene of a robot: the robot from its URDF, primitive soles with 6-axis
force/torque sensors, a pelvis IMU, a floor at z = 0 and position servos.

1 ms step, ``implicitfast`` integrator, elliptic friction cones, stiff contact (time
constant 5 ms on soles and floor), leg armature 0.1 kg m². Each joint is driven by one
position actuator with the robot file's servo gains whose force, the servo's and the
feed-forward's together, is clamped by MuJoCo to the joint's torque limit
(:attr:`RobotDescription.torque_limits`): the simulated robot never exceeds it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from shortcycle.exceptions import InputError
from shortcycle.footsteps.footstep import Side
from shortcycle.robot.description import RobotDescription
from shortcycle.simulation.environment import keep_log_off_disk
from shortcycle.simulation.mjcf import robot_spec

SOLE_BODY = {Side.LEFT: "l_sole_body", Side.RIGHT: "r_sole_body"}
SOLE_SITE = {Side.LEFT: "l_sole", Side.RIGHT: "r_sole"}
PUSH_SITE = "push"


#: Opacity of the feet and sole plates in the video: the ZMP and CoM markers lie under the
#: soles, where opaque feet hide them.
FOOT_ALPHA = 0.3


def see_through_feet(model: mujoco.MjModel, alpha: float = FOOT_ALPHA) -> None:
    """Draw each foot (the body holding a sole plate) and its sole plate with opacity
    ``alpha``; the physics does not read colours."""
    feet = {model.body(SOLE_BODY[side]).id for side in Side}
    feet |= {int(model.body_parentid[b]) for b in feet}
    for g in range(model.ngeom):
        if int(model.geom_bodyid[g]) in feet:
            material = int(model.geom_matid[g])
            if material >= 0:  # drawn in its own colour then (a material may be shared)
                model.geom_rgba[g, :3] = model.mat_rgba[material, :3]
            model.geom_rgba[g, 3] = alpha


@dataclass(frozen=True)
class SceneParameters:
    """Physics of the scene.

    Attributes:
        timestep: Simulation period [s].
        contact_time_constant: solref time constant of soles and floor [s].
        friction: Sliding friction of the soles.
        leg_armature: Rotor inertia added to each leg joint [kg m²].
        push_height: Height of the push point above the pelvis origin [m] (about 1 m above the floor).
        floor_bumps: Amplitude of a random, smooth height field on the floor [m] (0: flat), over
            10 m x 10 m from 2.5 m behind the start, flat within 0.4 m of the start.
        bumps_seed: Its seed.
    """

    timestep: float = 0.001
    contact_time_constant: float = 0.005
    friction: float = 1.0
    leg_armature: float = 0.1
    push_height: float = 0.22
    floor_bumps: float = 0.0
    bumps_seed: int = 0


def build_scene(
    description: RobotDescription, params: SceneParameters | None = None, visual_meshes: str | None = None
) -> mujoco.MjModel:
    """Compile the scene. Joint, actuator and sensor names follow the URDF.

    Args:
        description: The robot.
        params: Physics.
        visual_meshes: Folder of the URDF's ``.dae`` meshes, to add them as visual geoms
            (for rendering; they do not collide and weigh nothing).
    """
    keep_log_off_disk()
    params = params or SceneParameters()
    spec = robot_spec(description)
    if visual_meshes is not None:
        from shortcycle.simulation.visuals import add_visual_meshes

        add_visual_meshes(spec, description, visual_meshes)
        spec.compiler.discardvisual = False
    spec.option.timestep = params.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    solref = [params.contact_time_constant, 1.0]
    floor = spec.worldbody.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [50.0, 50.0, 0.1]
    checker = spec.add_texture()
    checker.name = "checker"
    checker.type = mujoco.mjtTexture.mjTEXTURE_2D
    checker.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    checker.width = checker.height = 256
    checker.rgb1 = [0.85, 0.85, 0.85]
    checker.rgb2 = [0.65, 0.68, 0.72]
    material = spec.add_material()
    material.name = "floor"
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "checker"
    material.texrepeat = [20.0, 20.0]
    floor.material = "floor"
    floor.solref = solref
    floor.friction = [params.friction, 0.005, 0.0001]
    if params.floor_bumps > 0.0:
        _add_bumps(spec, params, solref)
    light = spec.worldbody.add_light()
    light.pos = [0.0, 0.0, 4.0]
    light.dir = [0.0, 0.3, -1.0]
    light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    hx, hy = description.sole_half_size
    for side in Side:
        ankle_joint = description.leg_joints[side][-1]
        ankle_body = _body_of_joint(spec, ankle_joint)
        sole = ankle_body.add_body()
        sole.name = SOLE_BODY[side]
        sole.pos = list(description.sole_offset)
        geom = sole.add_geom()
        geom.name = f"{SOLE_SITE[side]}_geom"
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.size = [hx, hy, 0.005]
        geom.pos = [0.0, 0.0, 0.005]
        geom.solref = solref
        geom.friction = [params.friction, 0.005, 0.0001]
        geom.mass = 0.0
        geom.rgba = [0.2, 0.2, 0.25, 1.0]
        site = sole.add_site()
        site.name = SOLE_SITE[side]
        for kind in (mujoco.mjtSensor.mjSENS_FORCE, mujoco.mjtSensor.mjSENS_TORQUE):
            sensor = spec.add_sensor()
            sensor.name = (
                f"{SOLE_SITE[side]}_{'force' if kind == mujoco.mjtSensor.mjSENS_FORCE else 'torque'}"
            )
            sensor.type = kind
            sensor.objtype = mujoco.mjtObj.mjOBJ_SITE
            sensor.objname = SOLE_SITE[side]
    pelvis = spec.body(description.base_frame)
    imu = pelvis.add_site()
    imu.name = "imu"
    push = pelvis.add_site()
    push.name = PUSH_SITE
    push.pos = [0.0, 0.0, params.push_height]
    for kind, name in (
        (mujoco.mjtSensor.mjSENS_GYRO, "gyro"),
        (mujoco.mjtSensor.mjSENS_ACCELEROMETER, "accel"),
    ):
        sensor = spec.add_sensor()
        sensor.name = name
        sensor.type = kind
        sensor.objtype = mujoco.mjtObj.mjOBJ_SITE
        sensor.objname = "imu"
    legs = set(description.leg_joints[Side.LEFT]) | set(description.leg_joints[Side.RIGHT])
    for joint in spec.joints:
        if joint.type != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        if joint.name in legs:
            joint.armature = params.leg_armature
        else:
            joint.armature = 0.01
        kp, kv = description.servo_gains(joint.name)
        limit = description.torque_limits[joint.name]
        actuator = spec.add_actuator()
        actuator.name = joint.name
        actuator.target = joint.name
        actuator.trntype = mujoco.mjtTrn.mjTRN_JOINT
        actuator.set_to_position(kp=kp, kv=kv)
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.forcerange = [-limit, limit]
        # the importer caps the joint's actuation at the URDF's effort too, after the actuator:
        # the torque limit is the one cap (a limit above the effort was held at the effort)
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.actfrcrange = [-limit, limit]
    return spec.compile()


#: The height field of ``floor_bumps``: its centre and half size [m], its cells per side, the
#: bumps' width (Gaussian, in cells: 3 cells of 5 cm, bumps some 30 cm across) and the flat
#: radius around the start [m].
BUMPS_CENTRE, BUMPS_HALF, BUMPS_CELLS, BUMPS_SIGMA, BUMPS_FLAT = (2.5, 0.0), 5.0, 201, 3.0, 0.4


def bump_heights(amplitude: float, seed: int) -> np.ndarray:
    """The floor's heights [m] on the height field's grid, (rows along y, columns along x):
    seeded noise smoothed by a Gaussian, scaled to [0, amplitude], flat near the start."""
    from scipy.ndimage import gaussian_filter

    rng = np.random.default_rng(seed)
    field = gaussian_filter(rng.normal(size=(BUMPS_CELLS, BUMPS_CELLS)), BUMPS_SIGMA)
    field = (field - field.min()) / (field.max() - field.min())
    axis = np.linspace(-BUMPS_HALF, BUMPS_HALF, BUMPS_CELLS)
    x, y = np.meshgrid(axis + BUMPS_CENTRE[0], axis + BUMPS_CENTRE[1])
    distance = np.hypot(x, y)
    field *= np.clip((distance - BUMPS_FLAT) / BUMPS_FLAT, 0.0, 1.0)  # flat at the start, then rising
    return amplitude * field


def _add_bumps(spec: mujoco.MjSpec, params: SceneParameters, solref: list[float]) -> None:
    heights = bump_heights(params.floor_bumps, params.bumps_seed)
    field = spec.add_hfield()
    field.name = "bumps"
    field.nrow = field.ncol = BUMPS_CELLS
    field.size = [BUMPS_HALF, BUMPS_HALF, params.floor_bumps, 0.05]
    field.userdata = (heights / params.floor_bumps).ravel().tolist()
    geom = spec.worldbody.add_geom()
    geom.name = "bumps"
    geom.type = mujoco.mjtGeom.mjGEOM_HFIELD
    geom.hfieldname = "bumps"
    geom.pos = [BUMPS_CENTRE[0], BUMPS_CENTRE[1], 0.0]
    geom.solref = solref
    geom.friction = [params.friction, 0.005, 0.0001]
    geom.material = "floor"


def _body_of_joint(spec: mujoco.MjSpec, joint_name: str) -> mujoco.MjsBody:
    for body in spec.bodies:
        for joint in body.joints:
            if joint.name == joint_name:
                return body
    raise InputError("joint", f"{joint_name!r} is not a joint of the MuJoCo model")


def joint_addresses(
    model: mujoco.MjModel, names: tuple[str, ...]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """qpos, qvel and actuator indices of the named joints (numpy's index type, the quickest
    to index with)."""
    qpos = np.array([model.joint(n).qposadr[0] for n in names], dtype=np.intp)
    qvel = np.array([model.joint(n).dofadr[0] for n in names], dtype=np.intp)
    act = np.array([model.actuator(n).id for n in names], dtype=np.intp)
    return qpos, qvel, act
