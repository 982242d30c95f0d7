"""Operator priority (heavecomp.control.operator): the hoisting never starves compensation."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from heavecomp.cli import main
from heavecomp.control.operator import (
    COMPENSATION_SIGMAS,
    OPERATOR_MIN_SHARE,
    compensation_speed,
    operator_speed,
)


def test_compensation_speed_is_three_rms_tip_speeds() -> None:
    # closed form: z = A sin(w t) has RMS speed A w / sqrt(2); the 10-sample block means
    # (0.1 s) attenuate it by sinc(w T / 2) ~ 1 - 2e-4 at w = 0.8 rad/s, and their
    # differences (central, over 0.1 s) by another sinc: together < 0.1 %
    dt, a, w = 0.01, 1.3, 0.8
    t = np.arange(0, 100.0, dt)
    z = a * np.sin(w * t)
    want = COMPENSATION_SIGMAS * a * w / math.sqrt(2.0)
    assert compensation_speed(z, dt, 0.0) == pytest.approx(want, rel=2e-3)
    # white MRU noise: its known share of the differences' variance is removed (over
    # 5 seeds the estimate scattered by 0.3 % with 1000 blocks, hence 1 %; without the
    # correction it is 4.3 % high)
    rng = np.random.default_rng(1)
    noisy = z + 0.05 * rng.standard_normal(z.size)
    assert compensation_speed(noisy, dt, 0.05) == pytest.approx(want, rel=0.01)
    assert compensation_speed(noisy, dt, 0.0) > 1.03 * want  # (without the correction)
    assert compensation_speed(z[:20], dt, 0.0) == 0.0  # too short: no estimate


def test_operator_speed_cap() -> None:
    assert operator_speed(0.3, 1.0, 0.5) == (0.3, False)
    assert operator_speed(0.8, 1.0, 0.5) == (0.5, True)
    assert operator_speed(-0.8, 1.0, 0.5) == (-0.5, True)
    # a sea that needs the whole limit: the operator keeps his minimum share
    assert operator_speed(0.8, 1.0, 1.7) == (OPERATOR_MIN_SHARE, True)


@pytest.mark.parametrize("speed", [62.5, -62.5])
def test_a_full_speed_operator_no_longer_starves_the_compensation(speed, capsys) -> None:
    # issue 11: --operator-speed 62.5 (the winch's top speed) at Hs 3 m gave Pc -190 %
    # with limits active 99.6 % of the time; the operator is now limited to what the
    # compensation leaves, and the JSON says so
    rc = main(["simulate", "--mode", "displacement", "--hs", "3", "--controller",
               "pid-smith-ar", "--operator-speed", str(speed), "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["operator_limited_fraction"] == 1.0
    delivered = out["operator_speed_m_per_min"]
    assert 0.1 * 61.25 <= abs(delivered) < abs(speed) and math.copysign(1, delivered) == \
        math.copysign(1, speed)
    assert out["accuracy_pct"] > 95.0 and out["limit_fraction"] < 0.1
    assert out["faults"] == 0
