"""The closed loop of Fig. 1 on a :class:`~shortcycle.simulation.backend.Backend`:
Sec. 5 timing (``timing``), playback at the control period (``playback``), the
generation guard (``guard``), the log (``log``) and the loop (``controller``)."""

from shortcycle.closed_loop.controller import PushProfile, WalkingController, WalkResult
from shortcycle.closed_loop.log import SimLog
from shortcycle.closed_loop.realtime import RealtimeOptions

__all__ = ["PushProfile", "RealtimeOptions", "SimLog", "WalkResult", "WalkingController"]
