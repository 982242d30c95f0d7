"""The MRU wired into the runs (issue 19.1): white as before, ideal exact, inertial as modelled.

References: the white path against an explicit construction of v2's measurement (the
sea's components, the noise stream of :func:`heavecomp.motion.streams`, 0.02 m on each
sample); the inertial run's heave error against :func:`heavecomp.mru.predicted_heave_error`
(closed form). Statistics: the sensor part of the inertial error wanders with a
correlation time of 160-370 s, so one 580 s window estimates its RMS to only +-40-70 %
(seed 0 measures half the prediction); pooled over 12 seeds the mean square is within
about +-15 % (1 sigma) and the test allows +-30 %.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from heavecomp.motion import (
    streams,
    synthesize_tip_motion,
    tip_components,
    tip_motion_chunks,
    tip_spectrum,
)
from heavecomp.mru import predicted_heave_error
from heavecomp.scenarios import AHC_BENCH, bench_scenario
from heavecomp.sea import synthesize_derivatives
from heavecomp.system import MRU, MRU_ACCURACIES, MRU_MODELS

DT = 0.01
N = 70001  # 700 s at 100 Hz
K0 = 12000  # the metric window starts at 120 s
S4 = AHC_BENCH.cases[3]
SEA = bench_scenario(S4, "displacement", 0).sea


def test_white_is_v2s_measurement_bit_for_bit() -> None:
    mru = MRU()
    assert mru.model == "white" and mru.white_noise == 0.02 and mru.inertial(DT) is None
    m = synthesize_tip_motion(SEA, 3, DT, N, mru.white_noise, 0.5,
                              instrument=mru.inertial(DT))
    # v2 written out: the tip's components, then 0.02 m x the noise stream on each sample
    omega, c, _ = tip_components(SEA, 3)
    _, noise_rng = streams(3)
    z = synthesize_derivatives(omega, c, 0.0, DT, N + 50, (0, 1, 2))[0][:N]
    assert np.array_equal(m.z, z)
    assert np.array_equal(m.z_meas, z + 0.02 * noise_rng.standard_normal(N))
    assert m.mru_rate is None and m.mru_accel is None


def test_white_run_is_the_default_run() -> None:
    from heavecomp.simulation import simulate

    a = simulate(bench_scenario(S4, "displacement", 0), "pid-smith-ar").metrics
    b = simulate(bench_scenario(S4, "displacement", 0, mru_model="white"),
                 "pid-smith-ar").metrics
    assert a.accuracy == b.accuracy and a.information_limit == b.information_limit
    assert abs(b.mru_heave_error - 0.02) < 0.001  # 58,000 samples of 0.02 m noise


def test_ideal_has_no_error() -> None:
    from heavecomp.simulation import simulate

    sc = bench_scenario(S4, "speed", 1, mru_model="ideal")
    res = simulate(sc, "pid-smith-ar", keep_traces=True)
    assert np.array_equal(res.motion.z_meas, res.motion.z)
    assert res.metrics.mru_heave_error == 0.0
    assert res.metrics.information_limit > 0.999  # noise-free: almost perfect forecasts


@pytest.mark.parametrize("accuracy", MRU_ACCURACIES)
def test_inertial_error_matches_the_closed_form_pooled_over_seeds(accuracy: str) -> None:
    inst = MRU(model="inertial", accuracy=accuracy).inertial(DT)
    ms = []
    for seed in range(12):
        m = synthesize_tip_motion(SEA, seed, DT, N, 0.0, 0.5, instrument=inst)
        assert m.latency == inst.latency and m.mru_rate is not None
        ms.append(float(np.mean((m.z_meas - m.z)[K0:] ** 2)))
    w = np.linspace(1e-4, 12.0, 200001)
    predicted = predicted_heave_error(inst, w, tip_spectrum(SEA, None, w)).total
    assert 0.7 < math.sqrt(np.mean(ms)) / predicted < 1.3, (math.sqrt(np.mean(ms)), predicted)
    # coloured, not white: the error's lag-1 s autocorrelation is near 1
    e = (m.z_meas - m.z)[K0:]
    e = e - e.mean()
    assert float(np.mean(e[100:] * e[:-100]) / np.mean(e * e)) > 0.9


def test_inertial_same_seed_same_numbers_and_rate_is_the_heave_derivative() -> None:
    inst = MRU(model="inertial").inertial(DT)
    a = synthesize_tip_motion(SEA, 5, DT, 20001, 0.0, 0.5, instrument=inst)
    b = synthesize_tip_motion(SEA, 5, DT, 20001, 0.0, 0.5, instrument=inst)
    c = synthesize_tip_motion(SEA, 6, DT, 20001, 0.0, 0.5, instrument=inst)
    for x, y in ((a.z_meas, b.z_meas), (a.mru_rate, b.mru_rate), (a.mru_accel, b.mru_accel)):
        assert np.array_equal(x, y)
    assert not np.allclose(a.z_meas - a.z, c.z_meas - c.z, atol=1e-4)
    # the rate output is the heave's derivative (one chain): central differences agree
    # to the Tustin step, O((w dt)^2) ~ 1e-3 relative at the wave frequencies
    d = (a.z_meas[2:] - a.z_meas[:-2]) / (2 * DT)
    assert np.max(np.abs(d - a.mru_rate[1:-1])) < 2e-3 * np.max(np.abs(a.mru_rate))


def test_inertial_chunks_and_live_chunks_equal_one_call() -> None:
    from heavecomp.live.simulator import _Sea

    inst = MRU(model="inertial").inertial(DT)
    one = synthesize_tip_motion(SEA, 2, DT, 30000, 0.0, 0.5, instrument=inst)
    pieces = [p for _, p, _ in tip_motion_chunks(SEA, 2, DT, 30000, 0.0, 0.5, chunk=7000,
                                                 instrument=inst)]
    for name in ("z_meas", "mru_rate", "mru_accel"):
        joined = np.concatenate([getattr(p, name) for p in pieces])
        np.testing.assert_allclose(joined, getattr(one, name), rtol=0, atol=1e-9)
    sc = bench_scenario(S4, "displacement", 2, mru_model="inertial")
    sea = _Sea(sc)
    live = np.concatenate([sea.chunk(0, 10000)["z_meas"], sea.chunk(10000, 10000)["z_meas"],
                           sea.chunk(25000, 5000)["z_meas"]])  # 20000..25000 skipped
    np.testing.assert_allclose(live[:20000], one.z_meas[:20000], rtol=0, atol=1e-9)
    np.testing.assert_allclose(live[20000:], one.z_meas[25000:], rtol=0, atol=1e-9)


def test_long_run_equals_one_run_with_an_inertial_mru() -> None:
    from heavecomp.simulation import simulate
    from heavecomp.simulation.stream import simulate_long

    sc = bench_scenario(S4, "displacement", 0, mru_model="inertial")
    a = simulate(sc, "pid-smith-ar").metrics
    b = simulate_long(sc, "pid-smith-ar", chunk_s=170.0).metrics
    assert a.accuracy == pytest.approx(b.accuracy, abs=1e-9)
    assert a.information_limit == pytest.approx(b.information_limit, abs=1e-9)
    assert a.mru_heave_error == pytest.approx(b.mru_heave_error, rel=1e-9)


def test_generalised_wiener_reduces_to_the_white_one_and_knows_a_delay() -> None:
    from heavecomp.predict.wiener import WienerPredictor, autocovariance

    omega = np.linspace(0.01, 6.0, 6000)
    s = tip_spectrum(SEA, None, omega)
    g = np.geomspace(1e-4, 300.0, 500)
    white = WienerPredictor.from_spectrum(omega, s, DT, 0.02, 0.51)
    gen = WienerPredictor.from_measurement(omega, s, DT, 0.51, np.ones(omega.size), g,
                                           np.zeros(g.size), noise_std=0.02)
    np.testing.assert_allclose(gen.w_pos, white.w_pos, rtol=1e-9, atol=1e-12)
    assert gen.error_variance == pytest.approx(white.error_variance, rel=1e-9)
    # a pure delay H = exp(-jwL): the cross-covariance is R(s + L), on both sum paths
    lags = np.arange(100) * DT
    h = np.exp(-1j * omega * 0.3)
    for n in (100, 10):  # >= 64: chirp-z; fewer: the direct sum
        np.testing.assert_allclose(autocovariance(omega, s * np.conj(h), lags[:n]),
                                   autocovariance(omega, s, lags[:n] + 0.3),
                                   rtol=1e-9, atol=1e-12)


def test_cli_choices_are_the_systems() -> None:
    from heavecomp import cli

    assert set(cli.MRU_MODELS) == set(MRU_MODELS)
    assert cli.MRU_ACCURACIES == MRU_ACCURACIES


def test_mru_validation_names_the_field() -> None:
    from heavecomp._validation import HeavecompInputError

    with pytest.raises(HeavecompInputError, match="MRU model 'gyro'"):
        MRU(model="gyro")
    with pytest.raises(HeavecompInputError, match="MRU accuracy"):
        MRU(model="inertial", accuracy="1cm")


def test_rig_mru_section_round_trips_and_defaults_to_white() -> None:
    from dataclasses import replace
    from tomllib import loads

    from heavecomp.rig import Rig, parse_rig

    rig = Rig.default()
    assert rig.mru.model == "white" and rig.system().mru.model == "white"
    text = rig.to_toml()
    assert 'model = "white"' in text and 'one of "white", "inertial", "ideal"' in text
    ours = replace(rig, mru=replace(rig.mru, model="inertial", accuracy="2cm-2pct"))
    back = parse_rig(loads(ours.to_toml()))
    assert back.system().mru == MRU(model="inertial", accuracy="2cm-2pct")


def test_simulate_json_and_out_carry_the_mru(tmp_path, capsys) -> None:
    from heavecomp.cli import main

    out = tmp_path / "run"
    assert main(["simulate", "--mode", "displacement", "--hs", "2", "--controller",
                 "pid-smith-ar", "--mru-model", "inertial", "--json", "--out", str(out),
                 "--format", "csv"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["mru"]["model"] == "inertial" and d["mru"]["class"] == "5cm-5pct"
    assert d["mru"]["corner_period_s"] == 900.0 and d["mru"]["output_latency_s"] == 0.02
    assert 0.005 < d["mru_heave_error_m"] < 0.2
    assert 90.0 < d["accuracy_pct"] < d["information_limit_pct"] < 100.0
    for key in ("mru_noise_m", "mru_latency_s", "accuracy_pct"):  # the old keys stay
        assert key in d
    csv = next(out.rglob("*.csv"))
    head = csv.read_text().splitlines()[0].split(",")
    for col in ("tip_z_m", "mru_z_m", "mru_heave_m", "mru_heave_rate_m_per_s",
                "mru_accel_m_per_s2"):
        assert col in head
