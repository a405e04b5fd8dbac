"""Perturbations of the simulated world (``--perturb KEY=VALUE[,KEY=VALUE...]``): the robot
and its surroundings differ from the controller's model, which stays as it is.

Keys (SI units; each default leaves the world as the model has it):

- ``slope_pitch``, ``slope_roll`` [rad]: an inclined floor the controller does not know,
  simulated as gravity tilted in the floor's frame (z stays the floor's normal); positive
  pitch is uphill along +x (gravity pulls towards -x), positive roll uphill along +y.
- ``floor_bumps`` [m]: a floor of smooth random bumps up to this high (seeded), flat at the
  start.
- ``friction``: the sliding friction of the soles and the floor (1.0 in the model; 1.0, the
  default, leaves a scene's own ``SceneParameters.friction`` as it is).
- ``mass_scale``: every body's mass and inertia times this.
- ``torso_com_x``, ``torso_com_y`` [m]: the pelvis body's centre of mass moved by this.
- ``servo_scale``: the servos' stiffness and damping times this (the feed-forward is still
  sent for the nominal gains, so it too is scaled).
- ``ft_noise`` [N], ``torque_noise`` [N m], ``gyro_noise`` [rad/s]: Gaussian noise (standard
  deviation) on the sole sensors' forces and torques and on the gyro, every period.
- ``sensor_delay`` [ms]: the measurements (joint encoders, sole sensors, IMU) reach the
  controller this many periods late; the time and the simulator's truth (for pushes,
  falls and the logs) are not delayed.
- ``seed``: the noise's seed (0 by default).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np
from numpy.typing import NDArray

from shortcycle.exceptions import InputError, shown

Array = NDArray[np.float64]

#: Largest magnitudes accepted, so that a typo is refused rather than simulated.
LIMITS = {
    "slope_pitch": (-0.35, 0.35),
    "slope_roll": (-0.35, 0.35),
    "floor_bumps": (0.0, 0.05),
    "friction": (0.05, 5.0),
    "mass_scale": (0.5, 2.0),
    "torso_com_x": (-0.1, 0.1),
    "torso_com_y": (-0.1, 0.1),
    "servo_scale": (0.1, 10.0),
    "ft_noise": (0.0, 200.0),
    "torque_noise": (0.0, 50.0),
    "gyro_noise": (0.0, 1.0),
    "sensor_delay": (0.0, 50.0),
    "seed": (0.0, 2.0**31 - 1.0),  # a 32-bit signed integer
}


@dataclass(frozen=True)
class Perturbation:
    """How the simulated world differs from the model (see the module's docstring)."""

    slope_pitch: float = 0.0
    slope_roll: float = 0.0
    floor_bumps: float = 0.0
    friction: float = 1.0
    mass_scale: float = 1.0
    torso_com_x: float = 0.0
    torso_com_y: float = 0.0
    servo_scale: float = 1.0
    ft_noise: float = 0.0
    torque_noise: float = 0.0
    gyro_noise: float = 0.0
    sensor_delay: float = 0.0
    seed: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            low, high = LIMITS[f.name]
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise InputError(f"--perturb {f.name}", f"must be a finite number, got {value!r}")
            if not low <= value <= high:
                raise InputError(
                    f"--perturb {f.name}", f"must be in [{low:.10g}, {high:.10g}], got {shown(value)}"
                )
        if self.seed != int(self.seed):
            raise InputError("--perturb seed", f"must be a whole number, got {shown(self.seed)}")
        if self.sensor_delay != int(self.sensor_delay):
            raise InputError(
                "--perturb sensor_delay",
                f"must be a whole number of 1 ms periods, got {shown(self.sensor_delay)}",
            )

    def changed(self) -> dict[str, float]:
        """The keys that differ from the model's world, with their values."""
        default = Perturbation()
        return {k: v for k, v in asdict(self).items() if v != getattr(default, k)}

    @property
    def noisy(self) -> bool:
        return bool(self.ft_noise or self.torque_noise or self.gyro_noise)

    def gravity(self, g: float = 9.81) -> Array:
        """Gravity in the floor's frame [m/s²]: tilted by the slope."""
        p, r = self.slope_pitch, self.slope_roll
        return np.array([-g * math.sin(p), -g * math.sin(r) * math.cos(p), -g * math.cos(r) * math.cos(p)])


def parse_perturbation(text: str | None) -> Perturbation:
    """The perturbation of ``KEY=VALUE[,KEY=VALUE...]`` (None or "" for none).

    Raises:
        InputError: An unknown key, a repeated key or a bad value, naming it.
    """
    return Perturbation(**perturbation_values(text))


def perturbation_values(text: str | None) -> dict[str, float]:
    """The keys ``KEY=VALUE[,KEY=VALUE...]`` gives, with their values (see
    :func:`parse_perturbation`, which raises the same errors)."""
    if not text:
        return {}
    known = [f.name for f in fields(Perturbation)]
    values: dict[str, float] = {}
    for item in text.split(","):
        key, sep, value = item.strip().partition("=")
        key = key.strip()
        if not sep or not key:
            raise InputError("--perturb", f"must be KEY=VALUE[,KEY=VALUE...], got {item.strip()!r}")
        if key not in known:
            raise InputError(f"--perturb {key}", f"is not a perturbation (known: {', '.join(known)})")
        if key in values:
            raise InputError(f"--perturb {key}", "is given twice")
        try:
            values[key] = float(value)
        except ValueError:
            raise InputError(f"--perturb {key}", f"must be a number, got {value.strip()!r}") from None
    return values


def apply_to_model(model: object, perturbation: Perturbation, base_body: str, sole_geoms: list[str]) -> None:
    """Change the compiled MuJoCo ``model`` as ``perturbation`` says (gravity, friction,
    masses, the pelvis' centre of mass, the servos)."""
    import mujoco

    assert isinstance(model, mujoco.MjModel)
    p = perturbation
    model.opt.gravity[:] = p.gravity(float(np.linalg.norm(model.opt.gravity)))
    floors = ["floor"] + (
        ["bumps"] if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "bumps") >= 0 else []
    )
    if p.friction != Perturbation.friction:  # else the scene's own (SceneParameters.friction)
        for name in [*sole_geoms, *floors]:
            model.geom(name).friction[0] = p.friction
    if p.mass_scale != 1.0:
        model.body_mass[1:] *= p.mass_scale
        model.body_inertia[1:] *= p.mass_scale
    base = model.body(base_body).id
    model.body_ipos[base, 0] += p.torso_com_x
    model.body_ipos[base, 1] += p.torso_com_y
    if p.servo_scale != 1.0:
        model.actuator_gainprm[:, 0] *= p.servo_scale
        model.actuator_biasprm[:, 1] *= p.servo_scale
        model.actuator_biasprm[:, 2] *= p.servo_scale
