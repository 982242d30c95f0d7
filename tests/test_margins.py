"""Stability margins of the loops (heavecomp.control.margins)."""

from __future__ import annotations

import numpy as np
import pytest

from heavecomp.control.margins import (
    closed_loop_matrix,
    loop_margins,
    model_errors,
    robust_gains,
    spectral_radius,
)
from heavecomp.control.pid import PIDGains
from heavecomp.control.tuning import step_response
from heavecomp.delay import DeadTime
from heavecomp.hydraulics import HydraulicWinch
from heavecomp.plant import DiscreteDrive
from heavecomp.simulation.setup import robust_tuning, tuned

W = HydraulicWinch()
TAU, DT = 0.5, 0.01
DRIVE = DiscreteDrive.build(W, DeadTime(TAU, DT))


@pytest.mark.parametrize("speed", [False, True], ids=["displacement", "speed"])
def test_spectral_radius_agrees_with_the_step_response(speed: bool) -> None:
    # PID alone around the delayed drive (the loop step_response simulates): the tuned
    # gains decay, gains 5x the ones that give 10:1 grow; the eigenvalue test must agree
    g = tuned(W, TAU, DT, speed, False).gains
    assert spectral_radius(closed_loop_matrix(DRIVE, g, speed, smith=False)) < 1.0
    y = step_response(DRIVE, g, speed, True, 200.0)
    assert np.all(np.isfinite(y)) and abs(y[-1] - 1.0) < 0.01
    bad = PIDGains(kp=5.0 * tuned(W, TAU, DT, speed, False).kp_proportional_only)
    assert spectral_radius(closed_loop_matrix(DRIVE, bad, speed, smith=False)) > 1.0
    y_bad = step_response(DRIVE, bad, speed, True, 200.0)
    assert not np.all(np.isfinite(y_bad)) or np.max(np.abs(y_bad[-500:])) > 10.0


@pytest.mark.parametrize("speed", [False, True], ids=["displacement", "speed"])
def test_smith_gains_without_smith_are_unstable(speed: bool) -> None:
    g = tuned(W, TAU, DT, speed, True).gains
    assert spectral_radius(closed_loop_matrix(DRIVE, g, speed)) < 1.0  # with the predictor
    assert spectral_radius(closed_loop_matrix(DRIVE, g, speed, smith=False)) > 1.0


@pytest.mark.parametrize("speed", [False, True], ids=["displacement", "speed"])
def test_paper_smith_loop_is_fragile_recommended_is_not(speed: bool) -> None:
    paper = tuned(W, TAU, DT, speed, True).gains
    robust = robust_tuning(W, TAU, DT, speed).gains
    errors = model_errors(DRIVE, 0.3)
    # the paper's high-gain Smith loop goes unstable when the model's dead time is 30 % off
    assert spectral_radius(closed_loop_matrix(DRIVE, paper, speed, errors["tau -30%"])) > 1.0
    # the detuned loop is stable with every +-30 % error, and has real margins
    for name, model in errors.items():
        m = loop_margins(DRIVE, robust, speed, model=model)
        assert m.stable, name
    nominal = loop_margins(DRIVE, robust, speed)
    assert nominal.gain_up > 1.3  # > 2.3 dB
    assert nominal.delay_margin >= 0.15  # tolerates 30 % more dead time
    assert robust.kp < paper.kp


def test_robust_gains_reports_a_positive_worst_case_decay() -> None:
    g, alpha, sigma = robust_gains(DRIVE, tuned(W, TAU, DT, False, True).gains, False)
    assert 0.0 < alpha <= 1.0 and sigma > 0.0
    assert g.ti == tuned(W, TAU, DT, False, True).gains.ti
