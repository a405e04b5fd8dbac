"""Campaigns on a Ray instance whose worker dies (a file of its own: Ray's start takes a few
seconds, which the test runner can then spend beside the other files)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from campaign_fakes import dying_fake_run, rows_of
from shortcycle.campaign.runner import RUNS, CampaignRunError, run_campaign
from shortcycle.campaign.spec import load_campaign


@pytest.mark.slow
def test_a_ray_worker_that_dies_stops_the_campaign_on_one_line(tmp_path) -> None:
    ray = pytest.importorskip("ray")
    from shortcycle.campaign.executors import RayExecutor

    text = 'scenario = "in-place"\n[grid]\npush = ["5.9:8:0", "5.9:8:-90"]\n'
    (tmp_path / "c.toml").write_text(text)
    campaign = load_campaign(str(tmp_path / "c.toml"))
    # the tests' folder on the Ray workers' path, for the run function
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        runtime_env={
            "env_vars": {
                "PYTHONPATH": os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")])
            }
        },
    )
    try:
        with pytest.raises(CampaignRunError, match="WorkerCrashedError") as info:
            run_campaign(campaign, tmp_path, RayExecutor(dying_fake_run, "local", 2), progress=False)
    finally:
        ray.shutdown()
    assert "\n" not in str(info.value)
    assert [r["push"] for r in rows_of(tmp_path / RUNS)] == ["5.9:8:0"]  # finished before it died
