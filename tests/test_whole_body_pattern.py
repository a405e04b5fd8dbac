"""The whole-body pattern: its multibody ZMP recomputed from pattern.csv stays
within ptor = 20 mm of the reference at every sample, by the correction alone (no
landing moved), with an RMS of at most 3 mm, on the forward walk and on a walk that
bends the torso and swings arms and waist; the uncorrected pattern is at least twice
as far off."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import zmp_from_csv
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.pattern import read_csv, write_csv
from shortcycle.planning import run_plan
from shortcycle.robot.model import RobotModel
from shortcycle.scenario_library import builtin_scenarios


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel()


def run(table, name: str, correction: bool, tmp_path_factory):
    result = run_plan(
        builtin_scenarios()[name], generator=PatternGenerator(table=table, correction=correction)
    )
    path = tmp_path_factory.mktemp(name) / "pattern.csv"
    write_csv(path, result.pattern.columns())
    return result, path


@pytest.mark.slow
@pytest.mark.parametrize("name", ["forward", "posture-walk"])
def test_correction_at_least_halves_the_multibody_zmp_error(table, robot, tmp_path_factory, name) -> None:
    corrected, path = run(table, name, True, tmp_path_factory)
    _, raw_path = run(table, name, False, tmp_path_factory)
    reference = read_csv(path)
    zmp_ref = np.column_stack([reference["zmp_ref_x"], reference["zmp_ref_y"]])
    zmp = zmp_from_csv(path, robot)
    zmp_raw = zmp_from_csv(raw_path, robot)
    # the recomputation agrees with what the generator reported in step (i)
    inner = slice(1, -1)
    np.testing.assert_allclose(zmp[inner], corrected.pattern.stack("zmp_gen")[inner], atol=1e-6)
    error = np.linalg.norm(zmp[inner] - zmp_ref[inner], axis=1)
    error_raw = np.linalg.norm(zmp_raw[inner] - zmp_ref[inner], axis=1)
    rms, rms_raw = np.sqrt(np.mean(error**2)), np.sqrt(np.mean(error_raw**2))
    # ptor of eq. (20), the paper's tolerance of the generated ZMP: beyond it the generator
    # itself takes the motion as off target and moves a landing; the correction (g)-(i)
    # alone must keep it within, so no landing was moved (measured 12.0 mm forward, 14.6 mm
    # posture-walk)
    ptor = corrected.params.landing.zmp_tolerance
    assert ptor == 0.02
    assert error.max() <= ptor
    assert not any(e.kind == "adjusted" for e in corrected.events)
    # a regression guard, not a physical bound: measured 2.6 mm forward, 2.2 mm posture-walk
    # (README: 2.4, 1.8)
    assert rms <= 0.003
    assert rms <= 0.5 * rms_raw
    assert error.max() < error_raw.max()
    # the whole body really walked: the feet of the CSV are where the IK put them
    assert not any(e.kind == "unreachable" for e in corrected.events)


def test_an_untrusted_sample_takes_the_cart_table_zmp_and_the_held_model_error(table, monkeypatch) -> None:
    """Where the multibody ZMP is not trusted (every sample, made so here), (f) reports the
    cart-table ZMP plus the model error of the last cycle (so the model error is held there,
    not zeroed), and the generation goes on finite."""
    from helpers import forward_command
    from shortcycle.generation import cycle as core
    from shortcycle.robot.whole_body import WholeBody

    gen = PatternGenerator(table=table)
    gen.submit(forward_command(4))
    for _ in range(100):  # into the walk: a model error of some mm
        gen.cycle()
    held = gen.state.stage.model_error
    assert np.abs(held).max() > 1e-3
    real = WholeBody.trusted_zmp

    def nothing_trusted(self, q, T, locked=None):
        zmp, trusted = real(self, q, T, locked)
        return zmp, np.zeros_like(trusted)

    monkeypatch.setattr(WholeBody, "trusted_zmp", nothing_trusted)
    out = core.cycle(gen.setup, gen.state, gen.inputs())
    n = len(out.segment)
    assert out.segment.is_finite()
    np.testing.assert_allclose(out.segment.zmp_main, out.segment.zmp_cart + held[:n], rtol=0, atol=1e-12)
    # the model error handed on is the held one, one cycle on
    np.testing.assert_allclose(out.state.stage.model_error[: held.shape[0] - n], held[n:], rtol=0, atol=1e-12)
