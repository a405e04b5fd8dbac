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
