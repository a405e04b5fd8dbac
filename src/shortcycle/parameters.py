"""Parameters of the pattern generator, in SI units.

Defaults are the paper's values where it gives them (Sec. 3.2, Table 2) and
values chosen for JVRC-1 where it does not (documented per field).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any, ClassVar

from shortcycle.exceptions import InputError

#: Relative tolerance of "a whole number of samples".
_WHOLE_TOLERANCE = 1e-6


#: Largest ZMP tolerance ptor accepted from a user [m] (beyond it the adjustment never acts:
#: see ``adjust``), on the command line and in a campaign's grid.
MAX_PTOR = 1.0
#: Largest push impulse accepted from a user [N s] (``--push``, ``--impulse``, a robot file's
#: ``push_impulse``, a campaign's bisection): 1000 N s would throw the 62.4 kg JVRC-1 at 16 m/s.
MAX_IMPULSE = 1000.0


@dataclass(frozen=True)
class PreviewParameters:
    """ZMP preview control (paper Sec. 3, eqs. 1-8).

    Attributes:
        dt: Sampling period T of the pattern [s] (paper: 0.01).
        gravity: Gravitational acceleration g [m/s²].
        r1: Weight R1 on the squared ZMP tracking error (eq. 7).
        r2: Weight R2 on the squared jerk increment (eq. 7).
        preview_main: Preview length tp1 of the main pass [s] (paper: 1.6).
        preview_correction: Preview length tp2 of the correction pass [s] (paper: 0.7).
        zh_min: Smallest CoM height of the gain table [m].
        zh_max: Largest CoM height of the gain table [m].
        zh_step: Grid step of the gain table [m].
    """

    dt: float = 0.01
    gravity: float = 9.81
    r1: float = 1e7
    r2: float = 10.0
    preview_main: float = 1.6
    preview_correction: float = 0.7
    zh_min: float = 0.001
    zh_max: float = 1.000
    zh_step: float = 0.001

    prefix: ClassVar[str] = "preview"

    def __post_init__(self) -> None:
        _check_fields(self)
        if self.zh_max <= self.zh_min:
            raise InputError(
                "preview.zh_max", f"must be larger than zh_min = {self.zh_min} m, got {self.zh_max} m"
            )
        for name in ("preview_main", "preview_correction"):
            _check_whole_samples(f"preview.{name}", getattr(self, name), self.dt, "preview.dt", "s")
        _check_whole_samples(
            "preview.zh_max",
            self.zh_max - self.zh_min,
            self.zh_step,
            "preview.zh_step",
            "m",
            "zh_max - zh_min",
        )

    @property
    def n_main(self) -> int:
        """Number of preview samples N of the main pass."""
        return round(self.preview_main / self.dt)

    @property
    def n_correction(self) -> int:
        """Number of preview samples of the correction pass."""
        return round(self.preview_correction / self.dt)


@dataclass(frozen=True)
class GaitParameters:
    """Timing and geometry of the walk.

    Attributes:
        cycle: Regeneration period s [s] (paper: 0.02).
        com_height: Height of the CoM above the floor while walking [m]; this
            is zh of the cart-table model. JVRC-1 with bent knees: 0.80.
        step_duration: Default step duration, mid double support to mid double
            support [s].
        double_support_duration: Default double-support duration [s].
        step_height: Peak height of the free foot [m].
        swing_xy_start: Fraction of the single-support time after lift-off at
            which horizontal free-foot motion begins (``ts`` of spec Sec. 5).
        swing_xy_end: Fraction of the single-support time at which horizontal
            free-foot motion ends (``te``); lift-off and touch-down are vertical.
        start_duration: Double support at the start of a walk [s]. The ZMP
            reference rests between the feet for its first half, so that
            preview control sees the shift coming, then moves to the first
            support foot. From rest the CoM must first push away from where
            it goes (non-minimum phase); 1.6 s keeps that ZMP error below
            10 mm on JVRC-1, 0.8 s gave 23 mm.
        stop_duration: Stop period after the last step, which a new step cannot
            interrupt (spec Sec. 3 (b)) [s].
        foot_spacing: Lateral distance between the sole centres when the feet
            are side by side [m]. JVRC-1 hips are 0.192 m apart.
        posture_transition: Time in which the upper body reaches a new posture
            command [s].
        max_stride_forward: Largest forward landing offset from the support
            foot the velocity planner commands [m].
        max_stride_backward: Largest backward landing offset [m].
        max_stride_lateral: Largest extra lateral opening of a step [m].
        max_turn: Largest yaw change of a step [rad].
    """

    cycle: float = 0.02
    com_height: float = 0.80
    step_duration: float = 0.8
    double_support_duration: float = 0.1
    step_height: float = 0.05
    swing_xy_start: float = 0.1
    swing_xy_end: float = 0.9
    start_duration: float = 1.6
    stop_duration: float = 1.0
    foot_spacing: float = 0.19
    posture_transition: float = 1.0
    max_stride_forward: float = 0.25
    max_stride_backward: float = 0.15
    max_stride_lateral: float = 0.10
    max_turn: float = 0.35

    prefix: ClassVar[str] = "gait"
    non_negative: ClassVar[frozenset[str]] = frozenset({"swing_xy_start"})

    def __post_init__(self) -> None:
        _check_fields(self)
        if not self.swing_xy_start < self.swing_xy_end <= 1.0:
            raise InputError(
                "gait.swing_xy_end",
                f"must be in (swing_xy_start = {self.swing_xy_start}, 1], got {self.swing_xy_end}",
            )
        if self.double_support_duration >= self.step_duration:
            raise InputError(
                "gait.double_support_duration",
                f"must be shorter than step_duration = {self.step_duration} s, "
                f"got {self.double_support_duration} s",
            )


#: Shortest single support a step may have [s]: what a step command may ask for
#: (:mod:`shortcycle.footsteps.commands`) and what the quick timing may leave.
MIN_SINGLE_SUPPORT = 0.2


@dataclass(frozen=True)
class LandingParameters:
    """Landing region (Fig. 7), free-leg limits (Table 2) and foot placement adjustment (Sec. 7).

    The region is expressed in the support-foot frame, with ``e`` the lateral
    offset of the landing outwards (away from the support foot) and ``dx`` its
    forward offset. A landing is inside when

    * ``dx² + (e - spacing)² <= radius²`` (the disc around the neutral landing),
    * ``|e - spacing| <= band / 2`` (the lateral band),
    * ``e >= min_distance + min_distance_per_yaw |θ|`` (the feet keep apart, more
      when they are turned against each other), the disc cut by this line being
      the half-disc of Fig. 7,
    * ``-max_yaw_in <= θ <= max_yaw_out`` for the relative yaw θ (outwards positive).

    JVRC-1 defaults: legs of 0.75 m and 0.2 m long soles allow strides of
    0.25 m from the neutral landing (radius); the soles are 0.084 m wide, so
    the centres stay at least 0.14 m apart (5.6 cm between the edges), plus
    0.1 m per radian of relative yaw (the sole's half length swept by the
    turn); the lateral band of 0.2 m lets a foot open by 0.1 m; turning out by
    up to 0.5 rad per step and in by 0.2 rad. Limits of Table 2 (HRP-2).

    Attributes:
        radius: Disc radius a [m].
        band: Band width w [m].
        min_distance: Minimum lateral distance d between the sole centres at zero relative yaw [m].
        min_distance_per_yaw: Growth of the minimum distance with |relative yaw| [m/rad].
        max_yaw_out: Largest outward relative yaw [rad].
        max_yaw_in: Largest inward relative yaw [rad].
        max_velocity: Free-foot velocity limits (x, y [m/s], yaw [rad/s]) in the support frame.
        max_acceleration: Free-foot acceleration limits (x, y [m/s²], yaw [rad/s²]).
        retreat_step: Resolution (x, y [m], yaw [rad]) of the landing search along the
            segment to the previous feasible target (the bisection stops below it; the closed
            form is exact).
        zmp_tolerance: ptor of eq. (20) [m].
        adjust: Adjust the landing to keep the ZMP error within ``zmp_tolerance``.
        quicken: With ``adjust``, also adjust the step timing when moving the landings
            leaves the error beyond ``quick_error`` (beyond the paper,
            :mod:`shortcycle.generation.step_timing`). On by default: it raises the
            pushes survived towards the foot in the air (the README's push map); False
            is the paper's adjustment alone.
        quick_error: The ZMP error that the landings' moves left [m] beyond which the step
            timing is adjusted.
        quick_tipping: ... and beyond which the ZMP change of the measured tipping alone must
            be [m] (the closed loop measures it; without it the timing stays): a push tips
            the robot, a model unlike the robot mostly less (measured on JVRC-1: a push of
            18 N s to the right while stepping, 66 to 227 mm; 6 mm floor bumps, 41 to 87 mm
            until the robot began to fall: they overlap). 0.06 m, chosen by campaign: the
            pushes survived as with the errors alone but one, and no fall in the robustness
            campaign (0.04 and 0.05 fell on bumps, 0.1 lost pushes; the README's "Landing
            changes" item 4).
        quick_single_support: The shortest single support of a step whose touch-down is
            brought forward in the air [s].
        quick_lead: A touch-down brought forward comes this long after the decision at
            the soonest [s].
        quick_clearance: A sole brought down sooner while rising below this height goes up
            to it first [m] (2 cm: a 4 mm bumpy floor's bumps and more; rising to the whole
            step height instead costs most of the early gain, see the README).
        quick_step_duration, quick_double_support: Duration and double support of the steps
            that begin within ``quick_for`` of the decision, when shorter than commanded [s].
        quick_for: See above [s]; zero: the steps not yet begun keep their timing.
    """

    radius: float = 0.25
    band: float = 0.2
    min_distance: float = 0.14
    min_distance_per_yaw: float = 0.1
    max_yaw_out: float = 0.5
    max_yaw_in: float = 0.2
    max_velocity: tuple[float, float, float] = (1.5, 0.5, 3.0)
    max_acceleration: tuple[float, float, float] = (15.0, 5.0, 30.0)
    retreat_step: tuple[float, float, float] = (0.0025, 0.0025, 0.025)
    zmp_tolerance: float = 0.02
    adjust: bool = True
    quicken: bool = True
    quick_error: float = 0.04
    quick_tipping: float = 0.06
    quick_single_support: float = 0.4
    quick_lead: float = 0.15
    quick_clearance: float = 0.02
    quick_step_duration: float = 0.5
    quick_double_support: float = 0.1
    quick_for: float = 1.0

    prefix: ClassVar[str] = "landing"
    non_negative: ClassVar[frozenset[str]] = frozenset(
        {"min_distance", "min_distance_per_yaw", "max_yaw_out", "max_yaw_in", "quick_for"}
    )

    def __post_init__(self) -> None:
        _check_fields(self)
        if self.quick_step_duration - self.quick_double_support < MIN_SINGLE_SUPPORT:
            raise InputError(
                "landing.quick_double_support",
                f"must leave at least {MIN_SINGLE_SUPPORT} s of single support in "
                f"quick_step_duration = {self.quick_step_duration} s, got {self.quick_double_support} s",
            )


@dataclass(frozen=True)
class Parameters:
    """All parameters of the generator."""

    preview: PreviewParameters = field(default_factory=PreviewParameters)
    gait: GaitParameters = field(default_factory=GaitParameters)
    landing: LandingParameters = field(default_factory=LandingParameters)

    def __post_init__(self) -> None:
        for name, kind in (
            ("preview", PreviewParameters),
            ("gait", GaitParameters),
            ("landing", LandingParameters),
        ):
            if not isinstance(getattr(self, name), kind):
                raise InputError(name, f"must be a {kind.__name__}, got {type(getattr(self, name)).__name__}")
        p, g = self.preview, self.gait
        _check_whole_samples("gait.cycle", g.cycle, p.dt, "preview.dt", "s")
        if round(g.cycle / p.dt) < 2:  # a playback joins a cycle to the next one's first two samples
            least = f"must be at least two samples ({2 * p.dt:g} s), got {g.cycle:g} s"
            raise InputError("gait.cycle", least)
        if not p.zh_min <= g.com_height <= p.zh_max:
            raise InputError(
                "gait.com_height",
                f"must be within the gain table's CoM heights [{p.zh_min}, {p.zh_max}] m "
                f"(com_height_range of a robot file; preview.zh_min, zh_max), got {g.com_height} m",
            )

    @property
    def horizon(self) -> float:
        """Time the references must cover beyond the start of a cycle [s]: s + tp2 + tp1."""
        return self.gait.cycle + self.preview.preview_main + self.preview.preview_correction


def _check_fields(obj: PreviewParameters | GaitParameters | LandingParameters) -> None:
    """Every number finite and positive (zero allowed for the fields in ``obj.non_negative``),
    triples element by element, flags bool; raises InputError naming ``<prefix>.<field>``."""
    non_negative: frozenset[str] = getattr(obj, "non_negative", frozenset())
    for f in fields(obj):
        name, value = f"{obj.prefix}.{f.name}", getattr(obj, f.name)
        kind = str(f.type)
        if kind == "bool":
            if not isinstance(value, bool):
                raise InputError(name, f"must be True or False, got {value!r}")
        elif kind.startswith("tuple"):
            if not isinstance(value, tuple) or len(value) != 3:
                raise InputError(name, f"must be a tuple of 3 numbers (x, y, yaw), got {value!r}")
            for i, element in enumerate(value):
                _check_number(f"{name}[{i}]", element, f.name in non_negative)
        else:
            _check_number(name, value, f.name in non_negative)


def _check_number(name: str, value: object, zero_allowed: bool) -> None:
    """``value`` a finite number, positive (or zero if ``zero_allowed``)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(name, f"must be a number, got {value!r}")
    if not math.isfinite(value):
        raise InputError(name, f"must be finite, got {value}")
    if value < 0.0 or (value == 0.0 and not zero_allowed):
        wanted = "zero or positive" if zero_allowed else "positive"
        raise InputError(name, f"must be {wanted}, got {value}")


def _check_whole_samples(
    name: str, value: float, sample: float, sample_name: str, unit: str, what: str = ""
) -> None:
    """``value`` a whole number (at least one) of ``sample``, both in ``unit``."""
    count = value / sample
    if round(count) < 1 or abs(count - round(count)) > _WHOLE_TOLERANCE * max(1.0, count):
        got = f"{what} = {value:g} {unit}" if what else f"{value:g} {unit}"
        raise InputError(
            name, f"must be a whole number of samples of {sample_name} = {sample:g} {unit}, got {got}"
        )


def robot_parameters(
    gait: Mapping[str, float],
    base: Parameters | None = None,
    landing: Mapping[str, Any] | None = None,
    com_height_range: tuple[float, float] | None = None,
) -> Parameters:
    """``base`` (by default, the defaults) with the gait and landing fields a robot file sets
    (:attr:`RobotDescription.gait`, :attr:`RobotDescription.landing`) and the CoM heights
    [m] its gain table covers (``zh_min``, ``zh_max`` of the preview parameters)."""
    base = base or Parameters()
    landing = landing or {}
    check_fields("gait", GaitParameters, gait)
    check_fields("landing", LandingParameters, landing)
    preview = base.preview
    try:
        if com_height_range is not None:
            preview = replace(preview, zh_min=com_height_range[0], zh_max=com_height_range[1])
        return replace(
            base, gait=replace(base.gait, **gait), landing=replace(base.landing, **landing), preview=preview
        )
    except InputError as exc:  # a value of the robot file: named as it is there
        field = exc.field.replace("preview.zh_min", "com_height_range").replace(
            "preview.zh_max", "com_height_range"
        )
        raise InputError(f"robot.{field}", exc.problem) from None


def check_fields(table: str, kind: type, values: Mapping[str, object]) -> None:
    """Refuse names that are not fields of the dataclass ``kind``, naming the first as
    ``robot.<table>.<name>``."""
    known = [f.name for f in fields(kind)]
    for name in values:
        if name not in known:
            raise InputError(
                f"robot.{table}.{name}", f"is not a {table} parameter (known: {', '.join(known)})"
            )
