"""Shared fixtures: one gain table per test session, in a private cache directory."""

from __future__ import annotations

import os
import tempfile

import pytest

os.environ.setdefault("SHORTCYCLE_CACHE_DIR", tempfile.mkdtemp(prefix="shortcycle-cache-"))
os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; must precede importing mujoco

from shortcycle.parameters import PreviewParameters
from shortcycle.preview.table import GainTable, load_gain_table


@pytest.fixture(scope="session")
def table() -> GainTable:
    """The default gain table (built once per session, then loaded from the cache)."""
    return load_gain_table(PreviewParameters(), progress=False)


#: The files that take longest (pytest --durations, 2026-12-17), longest first. The runner
#: hands out whole files (``--dist loadfile``) in collection order: started first, they no
#: longer leave one worker running the last of them alone (80 s of a 7-minute run before).
LONGEST_FIRST = (
    "test_simulation.py",
    "test_campaign.py",
    "test_realtime.py",
    "test_robot_file.py",
    "test_continuation.py",
    "test_careless_input.py",
    "test_push_sweep_small.py",
    "test_closed_loop_fast.py",
    "test_campaign_ray.py",
    "test_drive.py",
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Collect the files of :data:`LONGEST_FIRST` first, in its order (the rest as they were)."""
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
