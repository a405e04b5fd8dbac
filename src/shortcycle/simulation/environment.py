"""What the environment must offer MuJoCo, checked before MuJoCo is imported or a
simulation starts: a ``MUJOCO_GL`` value that MuJoCo accepts, and, for the viewer,
an X display that can be opened.

MuJoCo refuses a bad ``MUJOCO_GL`` when it is imported (a RuntimeError deep in
its import), and its viewer ends the process when the display cannot be
opened (after the whole simulation, writing ``MUJOCO_LOG.TXT`` into the working
folder). The checks here fail first, with an :class:`InputError` naming the
variable. :func:`keep_log_off_disk` makes MuJoCo's warnings and errors go to the
console only, never to ``MUJOCO_LOG.TXT``.
"""

from __future__ import annotations

import os
import platform
import shutil
import socket
import subprocess
from collections.abc import Mapping
from pathlib import Path

from shortcycle.exceptions import InputError

#: MUJOCO_GL values that MuJoCo accepts everywhere, lower-cased and stripped as MuJoCo
#: does (mujoco/rendering/classic/gl_context.py); "" is the same as unset.
_MUJOCO_GL_ANY = (
    "",
    "glfw",
    "enable",
    "enabled",
    "on",
    "true",
    "1",
    "disable",
    "disabled",
    "off",
    "false",
    "0",
)
#: Further values per platform.
_MUJOCO_GL_PLATFORM = {"Linux": ("egl", "osmesa", "glx"), "Windows": ("wgl",), "Darwin": ("cgl",)}
#: Seconds a display probe may take.
PROBE_TIMEOUT = 3.0
#: Host names of an X display that are this machine (probed over TCP on localhost).
_LOCAL_HOSTS = ("localhost", "127.0.0.1", "::1")
#: Hosts of a display reached through the local socket /tmp/.X11-unix/X<n>.
_SOCKET_HOSTS = ("", "unix")


def accepted_mujoco_gl(system: str | None = None) -> tuple[str, ...]:
    """The MUJOCO_GL values MuJoCo accepts on ``system`` (default: this one)."""
    return _MUJOCO_GL_ANY + _MUJOCO_GL_PLATFORM.get(system or platform.system(), ())


def check_mujoco_gl(environ: Mapping[str, str] | None = None) -> None:
    """Refuse a MUJOCO_GL that would make ``import mujoco`` fail.

    Raises:
        InputError: naming MUJOCO_GL, with the accepted values.
    """
    value = (os.environ if environ is None else environ).get("MUJOCO_GL", "")
    accepted = accepted_mujoco_gl()
    if value.lower().strip() not in accepted:
        shown = ", ".join(v for v in accepted if v in ("egl", "osmesa", "glfw", "glx", "wgl", "cgl"))
        raise InputError("MUJOCO_GL", f"MuJoCo does not accept {value!r} (use {shown}, or leave it unset)")


def parse_display(display: str) -> tuple[str, int]:
    """Host and display number of an X display name ``[host]:number[.screen]``.

    Raises:
        InputError: naming DISPLAY if the name is malformed.
    """
    host, sep, rest = display.rpartition(":")
    number = rest.split(".", 1)[0]
    if not sep or not number.isdigit():
        raise InputError("DISPLAY", f"{display!r} is not an X display name like ':0' or 'localhost:10.0'")
    return host.removeprefix("[").removesuffix("]"), int(number)


def display_problem(display: str) -> str | None:
    """Why the X display ``display`` cannot be opened, or None if it answers (or is on
    another host, which is not probed).

    A local display is probed by connecting to its socket (``/tmp/.X11-unix/X<n>``, or
    TCP port 6000 + n on localhost); where ``xdpyinfo`` is installed it then opens the
    display, which also checks the X authorisation.
    """
    host, number = parse_display(display)
    if host in _SOCKET_HOSTS:
        reachable = _unix_socket_answers(number)
    elif host in _LOCAL_HOSTS:
        reachable = _tcp_answers(host, 6000 + number)
    else:
        return None
    if not reachable:
        return f"no X server answers on {display!r}"
    return _xdpyinfo_problem(display)


def _unix_socket_answers(number: int) -> bool:
    """Whether an X server listens on the local socket of display ``number``, by path or,
    on Linux, in the abstract namespace."""
    path = f"/tmp/.X11-unix/X{number}"
    candidates = [path] if Path(path).exists() else []
    if platform.system() == "Linux":
        candidates.append("\0" + path)
    for address in candidates:
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
            sock.settimeout(PROBE_TIMEOUT)
            try:
                sock.connect(address)
            except OSError:
                continue
            return True
    return False


def _tcp_answers(host: str, port: int) -> bool:
    """Whether something listens on ``host`` (this machine) at TCP ``port``."""
    try:
        with socket.create_connection((host, port), timeout=PROBE_TIMEOUT):
            return True
    except OSError:
        return False


def _xdpyinfo_problem(display: str) -> str | None:
    """What ``xdpyinfo`` says when it cannot open ``display``; None if it can or is absent."""
    tool = shutil.which("xdpyinfo")
    if tool is None:
        return None
    try:
        done = subprocess.run(
            [tool, "-display", display],
            capture_output=True,
            text=True,
            timeout=PROBE_TIMEOUT,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"xdpyinfo could not open {display!r} ({type(exc).__name__})"
    if done.returncode == 0:
        return None
    lines = (done.stderr or done.stdout).strip().splitlines()
    return f"the X server on {display!r} refused the connection ({lines[0] if lines else 'xdpyinfo failed'})"


#: MUJOCO_GL values whose renderer draws in a window system's context (glfw: also the
#: "enable" family) and so needs a display even for a video; and those that turn it off.
_MUJOCO_GL_DISPLAY = ("glfw", "glx", "enable", "enabled", "on", "true", "1")
MUJOCO_GL_OFF = ("disable", "disabled", "off", "false", "0")


def check_video_renderer(environ: Mapping[str, str] | None = None) -> None:
    """Refuse, before the simulation, a video that MUJOCO_GL cannot render: rendering
    turned off, or a renderer that needs a display where none can be opened.

    Raises:
        InputError: naming MUJOCO_GL (or DISPLAY), with what to do instead.
    """
    env = os.environ if environ is None else environ
    value = env.get("MUJOCO_GL", "").lower().strip()
    instead = "use MUJOCO_GL=egl or osmesa, or run without the video"
    if value in MUJOCO_GL_OFF:
        raise InputError("MUJOCO_GL", f"is {value!r}: no video can be drawn ({instead})")
    if value in _MUJOCO_GL_DISPLAY:
        check_display(env, needs=f"MUJOCO_GL={value} draws the video on a display ({instead})")


def check_display(
    environ: Mapping[str, str] | None = None,
    needs: str = "--view needs a display (run without --view for the files)",
) -> None:
    """Refuse to start the viewer where it cannot open a window (Linux: DISPLAY unset,
    malformed, or no X server answering on it).

    Raises:
        InputError: naming DISPLAY.
    """
    if platform.system() != "Linux":
        return
    display = (os.environ if environ is None else environ).get("DISPLAY", "")
    if not display:
        raise InputError("DISPLAY", f"is not set: {needs}")
    problem = display_problem(display)
    if problem is not None:
        raise InputError("DISPLAY", f"{problem}: {needs}")


def keep_log_off_disk() -> None:
    """Send MuJoCo's warnings and errors to the console only, not to ``MUJOCO_LOG.TXT`` in
    the working folder (MuJoCo versions without a log configuration are left as they are)."""
    import mujoco

    config_type = getattr(mujoco, "MjLogConfig", None)
    if config_type is None:
        return
    config = config_type.get()
    if config.logto_file:
        config.logto_file = False
        config.set()
