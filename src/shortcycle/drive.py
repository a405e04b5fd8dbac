"""``shortcycle drive``: walking the robot live from the keyboard, in real time.

Keys: ``w``/``s`` forward/backward, ``a``/``d`` left/right, ``q``/``e`` turn left/right; a
held key asks for that velocity (:class:`DriveSpeeds`), a released one for zero (stepping
in place); ``space`` stops (the feet come together; the robot also stands until the first
motion key), ``p`` pushes the torso backwards (15 N s in 0.1 s, against
the robot's heading). A key script (``--keys FILE``, :func:`load_key_script`) replays timed
presses through the same input, headless.

The velocity asked is shaped as a joystick's is: the commanded velocity moves towards it
at a limited acceleration (:class:`DriveSpeeds`), and is sent at most once per cycle, so a
press does not throw the landing of the step in the air at once.
"""

from __future__ import annotations

import math
import signal
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from shortcycle.exceptions import InputError
from shortcycle.footsteps.commands import StopCommand, VelocityCommand
from shortcycle.scenarios import TimedCommand
from shortcycle.tomlfile import read_toml

Array = NDArray[np.float64]

#: The keys, and what each asks for (forward, left, turn-left signs).
MOTION_KEYS = {
    "w": (1.0, 0.0, 0.0),
    "s": (-1.0, 0.0, 0.0),
    "a": (0.0, 1.0, 0.0),
    "d": (0.0, -1.0, 0.0),
    "q": (0.0, 0.0, 1.0),
    "e": (0.0, 0.0, -1.0),
}
KEYS = (*MOTION_KEYS, "space", "p")
#: How long a key of a script is held by default [s].
DEFAULT_HOLD = 0.1
#: The longest drive [s] (a day): ``--duration`` and a key script's presses stay within it.
MAX_DURATION = 86400.0
#: The push of ``p``: impulse [N s] over duration [s].
PUSH_IMPULSE, PUSH_DURATION = 15.0, 0.1


@dataclass(frozen=True)
class DriveSpeeds:
    """Velocities of a held key and how fast the command may change.

    Attributes:
        vx: Forward (w) and backward (s) velocity [m/s].
        vy: Sideways velocity (a, d) [m/s].
        yaw_rate: Turning rate (q, e) [rad/s].
        acceleration: Largest change of the commanded velocity, (x [m/s²], y [m/s²],
            yaw [rad/s²]): 0.2 m/s is reached in 0.4 s, 0.3 rad/s in 0.3 s.
        period: The command is sent at most this often [s] (a generation cycle).
    """

    vx: float = 0.2
    vy: float = 0.1
    yaw_rate: float = 0.3
    acceleration: tuple[float, float, float] = (0.5, 0.25, 1.0)
    period: float = 0.02


@dataclass(frozen=True)
class Press:
    """One press of a key script: ``key`` pressed at ``t`` [s] and held ``hold`` [s]."""

    t: float
    key: str
    hold: float = DEFAULT_HOLD


def load_key_script(path: str | Path) -> tuple[Press, ...]:
    """The presses of a key script (TOML: ``[[press]]`` tables with ``t``, ``key`` and an
    optional ``hold``), in time order.

    Raises:
        InputError: The file is missing or not TOML, or a press is malformed (named).
    """
    file = Path(path)
    if not file.exists():
        raise InputError("--keys", f"no file {file}")
    data = read_toml(file, InputError, "--keys", "keys")  # a folder is said to be one there
    unknown = sorted(set(data) - {"press"})
    if unknown:
        raise InputError(f"keys.{unknown[0]}", "is not a field of a key script (only [[press]] tables)")
    presses = data.get("press", [])
    if not isinstance(presses, list) or not all(isinstance(p, dict) for p in presses):
        raise InputError("keys.press", "must be [[press]] tables")
    out = []
    for i, entry in enumerate(presses):
        name = f"keys.press[{i}]"
        extra = sorted(set(entry) - {"t", "key", "hold"})
        if extra:
            raise InputError(f"{name}.{extra[0]}", "is not a field of a press (t, key, hold)")
        key = entry.get("key")
        if key not in KEYS:
            raise InputError(f"{name}.key", f"must be one of {' '.join(KEYS)}, got {key!r}")
        t = _seconds(entry.get("t"), f"{name}.t")
        hold = _seconds(entry.get("hold", DEFAULT_HOLD), f"{name}.hold")
        out.append(Press(t, str(key), hold))
    return tuple(sorted(out, key=lambda p: p.t))


def _seconds(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(name, f"must be a number of seconds, got {value!r}")
    if not 0.0 <= value <= MAX_DURATION:
        raise InputError(name, f"must be in [0, {MAX_DURATION:g}] s, got {value:g}")
    return float(value)


class Driver:
    """Key presses and releases in, velocity commands and pushes out (a
    :class:`shortcycle.closed_loop.realtime.CommandSource`).

    Presses and releases may come from another thread (the viewer's); the loop asks
    :meth:`due` every period and :meth:`push_force` every period.

    Args:
        speeds: Velocities and acceleration limits.
        heading: The robot's heading now [rad] (for the push's direction).
    """

    def __init__(self, speeds: DriveSpeeds | None = None, heading: Callable[[], float] | None = None) -> None:
        self.speeds = speeds or DriveSpeeds()
        self.heading = heading or (lambda: 0.0)
        self._lock = threading.Lock()
        self._events: list[tuple[float, str, bool]] = []  # (t, key, down), in time order
        self._held: set[str] = set()
        self._commanded = np.zeros(3)
        self._sent: Array | None = None
        self._last_t = 0.0
        self._next_send = 0.0
        self._stopped = True  # standing until a motion key is pressed
        #: Commands sent, with their times (for the summary).
        self.sent: list[TimedCommand] = []
        #: Pushes: (start [s], force [N], world frame).
        self.pushes: list[tuple[float, Array]] = []

    def hold(self, key: str, t: float, duration: float) -> None:
        """``key`` down at simulated time ``t`` [s] and up ``duration`` [s] later; a key held
        again before it came up stays down until the new end (a viewer reports a held key
        as repeated presses, not as a release)."""
        with self._lock:
            self._events = [e for e in self._events if not (e[1] == key and not e[2] and e[0] >= t)]
            self._events.append((t, key, True))
            self._events.append((t + duration, key, False))

    def script(self, presses: tuple[Press, ...]) -> None:
        """Queue the presses of a key script, through :meth:`hold` as live keys are."""
        for p in presses:
            self.hold(p.key, p.t, p.hold)

    def state(self) -> dict[str, Any]:
        """The commanded velocity (vx, vy, yaw rate) and the keys held, for the screen."""
        return {"velocity": self._commanded.tolist(), "held": sorted(self._held), "stopped": self._stopped}

    def due(self, t: float) -> list[TimedCommand]:
        """The commands due by ``t`` [s]: the shaped velocity at most once per cycle, a stop
        when ``space`` is pressed."""
        out: list[TimedCommand] = []
        with self._lock:
            events = [e for e in self._events if e[0] <= t + 1e-9]
            self._events = [e for e in self._events if e[0] > t + 1e-9]
        events.sort(key=lambda e: e[0])
        for te, key, down in events:
            if key == "space":
                if down:
                    self._held.clear()
                    self._commanded[:] = 0.0
                    self._stopped = True
                    self._sent = None
                    out.append(self._record(TimedCommand(te, StopCommand())))
            elif key == "p":
                if down:
                    back = -np.array([math.cos(self.heading()), math.sin(self.heading()), 0.0])
                    force = PUSH_IMPULSE / PUSH_DURATION * back
                    self.pushes.append((te, force))
            elif down:
                self._held.add(key)
                self._stopped = False
            else:
                self._held.discard(key)
        target = self._target()
        step = np.asarray(self.speeds.acceleration) * max(0.0, t - self._last_t)
        self._last_t = t
        self._commanded += np.clip(target - self._commanded, -step, step)
        walking = not self._stopped or bool(self._held)
        if walking and t + 1e-9 >= self._next_send:
            if self._sent is None or np.any(np.abs(self._commanded - self._sent) > 1e-6):
                vx, vy, wz = (float(v) for v in self._commanded)
                out.append(self._record(TimedCommand(t, VelocityCommand(vx, vy, wz, eased=True))))
                self._sent = self._commanded.copy()
                self._next_send = t + self.speeds.period
        return out

    def _target(self) -> Array:
        s = self.speeds
        target = np.zeros(3)
        for key in self._held:
            if key in MOTION_KEYS:
                target += np.asarray(MOTION_KEYS[key]) * (s.vx, s.vy, s.yaw_rate)
        return np.clip(target, [-s.vx, -s.vy, -s.yaw_rate], [s.vx, s.vy, s.yaw_rate])

    def _record(self, timed: TimedCommand) -> TimedCommand:
        self.sent.append(timed)
        return timed

    def push_force(self, t: float) -> Array:
        """The push on the torso at ``t`` [s], world frame [N]."""
        if self.pushes:  # the last one, while it lasts
            start, force = self.pushes[-1]
            if start <= t < start + PUSH_DURATION:
                return force
        return np.zeros(3)


#: A key of the viewer stays down this long after its last press or repeat [s]: the
#: keyboard repeats a held key after about 0.5 s, then every 30 ms or so.
LIVE_HOLD = 0.6
#: GLFW key codes of the keys.
KEY_CODES = {ord(k.upper()): k for k in MOTION_KEYS} | {32: "space", ord("P"): "p"}


def run_drive(
    robot: Any,
    out: Path,
    duration: float,
    presses: tuple[Press, ...] | None = None,
    realtime: Any = None,
) -> dict[str, Any]:
    """Drive ``robot`` for ``duration`` [s] in real time: from the key script ``presses``
    headless, or from the keyboard in MuJoCo's viewer (``presses`` None); writes the usual
    logs and plots in ``out`` and returns the summary."""
    from shortcycle.closed_loop.realtime import RealtimeOptions
    from shortcycle.scenarios import Scenario
    from shortcycle.walk_command import run_controller, walk_controller, write_walk

    controller = walk_controller(robot=robot)
    backend: Any = controller.backend  # the MuJoCo backend: its observation gives the heading
    driver = Driver(heading=lambda: _yaw_wxyz(backend.observe().base_quaternion))
    what = "driven from the keyboard" if presses is None else "a key script"
    scenario = Scenario("drive", what, (), duration)
    options = realtime or RealtimeOptions()
    if presses is not None:
        driver.script(presses)
        options = RealtimeOptions(options.worker, options.pace, driver)
        result, gen, _ = run_controller(controller, scenario, driver.push_force, True, options, out)
    else:
        result, gen = _drive_in_viewer(controller, scenario, driver, options, out)
    minutes = max(result.sim_time, 1e-9) / 60.0
    adjusted = sum(1 for e in gen.events if e.kind == "adjusted")
    drive = {
        # times to the microsecond: the simulated clock sums its 1 ms periods (2.4999999999998 s)
        "commands": [
            {"t": round(c.t, 6), "command": type(c.command).__name__, **vars(c.command)} for c in driver.sent
        ],
        "pushes": [{"t": round(t, 6), "force_n": f.tolist()} for t, f in driver.pushes],
        "adjustments": adjusted,
        "adjustments_per_minute": adjusted / minutes,
    }
    return write_walk(result, gen, backend, scenario, out, video=False, extra={"drive": drive})


def _yaw_wxyz(q: Array) -> float:
    """Yaw [rad] of a quaternion w, x, y, z."""
    w, x, y, z = (float(v) for v in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _drive_in_viewer(
    controller: Any, scenario: Any, driver: Driver, options: Any, out: Path
) -> tuple[Any, Any]:
    """The run in MuJoCo's viewer, its keys fed to ``driver``; the screen shows the
    commanded velocity, the phase, the time and the late cycles."""
    import mujoco.viewer

    from shortcycle.closed_loop.realtime import RealtimeOptions
    from shortcycle.simulation.overlays import draw_markers, live_markers
    from shortcycle.walk_command import run_controller

    backend: Any = controller.backend
    clock = {"t": 0.0, "next": 0.0}
    interrupted = threading.Event()

    def interrupt(signum: int, frame: Any) -> None:  # the first Ctrl-C ends the drive at the
        # next cycle, as closing the viewer does; a second one interrupts at once
        interrupted.set()
        signal.signal(signal.SIGINT, signal.default_int_handler)

    def key(code: int) -> None:
        name = KEY_CODES.get(code)
        if name is not None:
            driver.hold(name, clock["t"], LIVE_HOLD if name in MOTION_KEYS else DEFAULT_HOLD)

    with mujoco.viewer.launch_passive(backend.model, backend.data, key_callback=key) as viewer:

        def refresh(t: float, segment: Any, observation: Any) -> None:
            clock["t"] = t
            if t < clock["next"]:
                return
            clock["next"] = t + 1.0 / 30.0
            vx, vy, wz = driver.state()["velocity"]
            late = sum(1 for e in controller.gen.events if e.kind == "continued")
            loaded = observation.sole_force_local[:, 2] > 20.0  # left, right
            phase = "DS" if loaded.all() else "LS" if loaded[0] else "RS" if loaded[1] else "-"
            markers = live_markers(
                controller.gen,
                segment,
                observation,
                driver.push_force(t),
                controller.gen.robot.sole_half_size,
            )
            with viewer.lock():
                viewer.user_scn.ngeom = 0
                draw_markers(viewer.user_scn, markers)
            viewer.set_texts(
                (
                    None,
                    None,
                    "t\nphase\nvx, vy\nyaw rate\nlate cycles\nkeys",
                    f"{t:.1f} s\n{phase}\n{vx:+.2f}, {vy:+.2f} m/s\n{wz:+.2f} rad/s\n{late}\n"
                    "w s a d q e, space, p",
                )
            )
            viewer.sync()

        def ended() -> bool:
            return interrupted.is_set() or not viewer.is_running()

        live = RealtimeOptions(options.worker, options.pace, driver, refresh, ended)
        before = signal.signal(signal.SIGINT, interrupt)
        try:
            result, gen, _ = run_controller(controller, scenario, driver.push_force, False, live, out)
        finally:
            signal.signal(signal.SIGINT, before)
    return result, gen
