"""The inertial MRU (heavecomp.mru): filter vs closed form, calibration, chunks, seeds.

References that share no code with the implementation: the discrete filter's response by
:func:`scipy.signal.sosfreqz` against the formula written out here; the RMS error of the
time-domain run against the class spec; the bias step against t^2 exp(-wc t) / 2.

Statistics: the sensor part of the error (noise and bias through the filter) wanders with a
correlation time of a few 1 / wc (160-370 s), so one 600 s run estimates its RMS to only
+-40-70 % (1 sigma, from the closed form (2 pi / T) int S_e^2 dw). The filter is linear, so
the error is the filter part (the true motion alone, one 600 s run per sea: wave periods,
well estimated) plus the sensor part (no motion, the mean square over seeds 0-39 of 600 s
runs: +-7-11 %); superposition is tested exactly.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
import pytest
from scipy import signal

from heavecomp._validation import HeavecompInputError
from heavecomp.motion import tip_components, tip_spectrum
from heavecomp.mru import (
    CALIBRATION_SWELL,
    InertialMRU,
    WhiteMRU,
    bias_step_peak,
    heave_transfer,
    measure,
    mru_class,
    mru_step,
    predicted_heave_error,
    start_state,
    warmup,
)
from heavecomp.scenarios import AHC_BENCH
from heavecomp.sea import SeaState, synthesize_derivatives

DT = 0.01
N = 60000  # 600 s at 100 Hz
SEAS = {c.case: SeaState(c.hs, c.tp) for c in AHC_BENCH.cases if c.case in ("S2", "S4", "S6")}
SEAS["swell16"] = CALIBRATION_SWELL
CLASSES = ("5cm-5pct", "2cm-2pct")


def _truth(sea: SeaState, seed: int, t0: float, n: int) -> np.ndarray:
    omega, c, _ = tip_components(sea, seed)
    return synthesize_derivatives(omega, c, t0, DT, n, (0, 1, 2))


def _run(mru: InertialMRU, sea: SeaState | None, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """600 s of MRU heave after its warm-up, and the true heave (zero without a sea)."""
    k = int(math.ceil(warmup(mru) / DT))
    if sea is None:
        z = az = np.zeros(k + N)
    else:
        z, _, az = _truth(sea, seed, -k * DT, k + N)
    out, _ = measure(mru, az, DT, np.random.default_rng(seed), discard=k)
    return out.heave, z[k:]


def _sensor_ms(mru: InertialMRU) -> float:
    return float(np.mean([np.mean(_run(mru, None, s)[0] ** 2) for s in range(40)]))


@pytest.fixture(scope="module")
def sensor_ms() -> dict[str, float]:
    return {name: _sensor_ms(mru_class(name)) for name in CLASSES}


def _closed_h(n: int, wc: float, latency: float, w: np.ndarray) -> np.ndarray:
    return (1j * w / (1j * w + wc)) ** n * np.exp(-1j * w * latency)


@pytest.mark.parametrize("name", CLASSES)
def test_discrete_filter_matches_the_closed_form(name: str) -> None:
    # heave / acceleration of the discrete chain: equal to G(j Omega) at the Tustin-warped
    # frequency Omega = (2/dt) tan(w dt/2) to rounding, and to G(jw) within the warping,
    # (n - 2 - n w/(w + wc)... ) ~ 2 (w dt)^2 / 12 relative: <= 1.3e-4 at 2 s periods
    from heavecomp.mru import _sections

    mru = replace(mru_class(name), latency=0.0)
    common, end_h, _ = _sections(mru)
    w = 2.0 * np.pi / np.linspace(2.0, 30.0, 200)
    _, hd = signal.sosfreqz(np.vstack([common, end_h]), worN=w * DT)
    n, wc = mru.order, mru.wc
    g = (1j * w) ** (n - 2) / (1j * w + wc) ** n
    assert np.max(np.abs(hd / g - 1.0)) < 2e-4
    warped = 2.0 / DT * np.tan(w * DT / 2.0)
    gw = (1j * warped) ** (n - 2) / (1j * warped + wc) ** n
    np.testing.assert_allclose(hd, gw, rtol=1e-9)
    np.testing.assert_allclose(heave_transfer(mru_class(name), w),
                               _closed_h(n, wc, mru_class(name).latency, w), rtol=1e-12)


@pytest.mark.parametrize("name", CLASSES)
@pytest.mark.parametrize("case", list(SEAS))
def test_rms_heave_error_within_30_percent_of_the_spec(name, case, sensor_ms) -> None:
    mru = mru_class(name)
    clean = replace(mru, accel_noise=0.0, bias_std=0.0)
    heave, z = _run(clean, SEAS[case], seed=7)
    ms = np.mean((heave - z) ** 2) + sensor_ms[name]
    spec = max(mru.spec_abs, mru.spec_pct * float(np.std(z)))
    assert 0.7 * spec < math.sqrt(ms) < 1.3 * spec, (math.sqrt(ms), spec)
    w = np.linspace(1e-4, 12.0, 200001)
    budget = predicted_heave_error(mru, w, tip_spectrum(SEAS[case], None, w))
    assert 0.7 * budget.spec < budget.total < 1.3 * budget.spec
    # the filter part agrees with the closed form to the sampling of one 600 s run
    assert abs(math.sqrt(np.mean((heave - z) ** 2)) / budget.filter - 1.0) < 0.25
    # the sensor part agrees with the closed form to its pooled scatter (40 runs)
    assert abs(math.sqrt(sensor_ms[name]) / math.hypot(budget.noise, budget.bias) - 1) < 0.2


def test_superposition_motion_plus_sensor() -> None:
    mru = mru_class("5cm-5pct")
    z, _, az = _truth(SEAS["S4"], 3, 0.0, 5000)
    full, _ = measure(mru, az, DT, np.random.default_rng(1))
    clean, _ = measure(replace(mru, accel_noise=0.0, bias_std=0.0), az, DT,
                       np.random.default_rng(1))
    sensor, _ = measure(mru, np.zeros_like(az), DT, np.random.default_rng(1))
    np.testing.assert_allclose(full.heave, clean.heave + sensor.heave, atol=1e-12)


@pytest.mark.parametrize("name", CLASSES)
def test_the_error_is_not_white(name: str) -> None:
    heave, z = _run(mru_class(name), SEAS["S4"], seed=2)
    e = (heave - z)[::100]  # 1 Hz
    e = e - e.mean()
    rho = float(np.dot(e[:-1], e[1:]) / np.dot(e, e))
    assert rho > 0.5, rho  # measured: 0.99 and more (a white error gives ~0)


@pytest.mark.parametrize("period", [30.0, 60.0, 120.0, 300.0])
def test_long_swell_lead_and_loss_agree_with_the_closed_form(period: float) -> None:
    mru = replace(mru_class("5cm-5pct"), latency=0.0, accel_noise=0.0, bias_std=0.0)
    w = 2.0 * np.pi / period
    k = int(math.ceil(warmup(mru) / DT))
    t = (np.arange(k + N) - k) * DT
    out, _ = measure(mru, -w * w * np.cos(w * t), DT, np.random.default_rng(0), discard=k)
    tt = t[k:]
    basis = np.column_stack([np.cos(w * tt), np.sin(w * tt)])
    c, s = np.linalg.lstsq(basis, out.heave, rcond=None)[0]
    gain, lead = math.hypot(c, s), math.atan2(-s, c)
    n, wc = mru.order, mru.wc
    assert gain < 1.0 and lead > 0.0
    assert abs(gain - (1 + (wc / w) ** 2) ** (-n / 2)) < 1e-4
    assert abs(lead - n * math.atan(wc / w)) < 1e-4


def test_chunks_give_the_same_numbers_and_seeds_repeat() -> None:
    mru = mru_class("5cm-5pct")
    _, _, az = _truth(SEAS["S6"], 0, 0.0, 20000)
    one, _ = measure(mru, az, DT, np.random.default_rng(5))
    rng = np.random.default_rng(5)
    state = start_state(mru, rng)
    parts = []
    for k0 in range(0, az.size, 3001):
        out, state = mru_step(mru, state, az[k0:k0 + 3001], rng)
        parts.append(out)
    for field in ("heave", "heave_rate", "accel"):
        np.testing.assert_allclose(np.concatenate([getattr(p, field) for p in parts]),
                                   getattr(one, field), rtol=0, atol=1e-12)
    again, _ = measure(mru, az, DT, np.random.default_rng(5))
    np.testing.assert_array_equal(again.heave, one.heave)
    other, _ = measure(mru, az, DT, np.random.default_rng(6))
    assert np.max(np.abs(other.heave - one.heave)) > 1e-6


def test_rate_is_the_derivative_and_latency_delays() -> None:
    mru = mru_class("5cm-5pct")
    _, _, az = _truth(SEAS["S4"], 1, 0.0, 10000)
    out, _ = measure(mru, az, DT, np.random.default_rng(0))
    # Tustin: (rate_k + rate_{k-1}) / 2 = (heave_k - heave_{k-1}) / dt exactly
    np.testing.assert_allclose(0.5 * (out.heave_rate[1:] + out.heave_rate[:-1]),
                               np.diff(out.heave) / DT, atol=1e-9)
    m = mru.delay_samples
    ref, _ = measure(replace(mru, latency=0.0), az, DT, np.random.default_rng(0))
    np.testing.assert_allclose(out.heave[m:], ref.heave[:-m], atol=1e-15)
    assert np.all(out.heave[:m] == 0.0)


@pytest.mark.parametrize("name", CLASSES)
def test_constant_bias_gives_the_stated_bounded_offset(name: str) -> None:
    mru = replace(mru_class(name), accel_noise=0.0, bias_std=0.0, latency=0.0)
    b0 = 1e-4  # [m/s^2]
    t_end = 40.0 / mru.wc
    n = int(t_end / DT)
    out, _ = measure(mru, np.full(n, b0), DT, np.random.default_rng(0))
    t = np.arange(n) * DT
    wc = mru.wc
    ref = b0 * t**2 * np.exp(-wc * t) / 2.0  # L^-1{1 / (s + wc)^3}, independent formula
    # Tustin integrates the step's first sample as a ramp: the discrete response is the
    # continuous one shifted by at most one sample, so within max|d ref/dt| dt
    slope = b0 * np.max(np.abs((t - wc * t**2 / 2.0) * np.exp(-wc * t)))
    np.testing.assert_allclose(out.heave, ref, rtol=0, atol=slope * DT)
    peak = b0 * bias_step_peak(mru)
    assert abs(np.max(np.abs(out.heave)) / peak - 1.0) < 1e-4
    assert abs(out.heave[-1]) < 1e-6 * peak  # back to zero: no steady offset


def test_warmup_forgets_the_start() -> None:
    mru = mru_class("5cm-5pct")
    n = int(math.ceil(warmup(mru) / DT))
    impulse = np.zeros(n + 1)
    impulse[0] = 1.0
    clean = replace(mru, accel_noise=0.0, bias_std=0.0, latency=0.0)
    out, _ = measure(clean, impulse, DT, np.random.default_rng(0))
    assert abs(out.heave[-1]) < 1e-4 * np.max(np.abs(out.heave))


def test_white_and_ideal_classes() -> None:
    z = np.sin(np.arange(N) * DT)
    out, state = measure(mru_class("white"), -z, DT, np.random.default_rng(0), z=z,
                         vz=np.cos(np.arange(N) * DT))
    assert state is None
    assert abs(np.std(out.heave - z) / 0.02 - 1.0) < 4.0 / math.sqrt(2 * N)  # 4 sigma
    ideal, _ = measure(mru_class("ideal"), -z, DT, np.random.default_rng(0), z=z, vz=z)
    np.testing.assert_array_equal(ideal.heave, z)
    assert isinstance(mru_class(), InertialMRU) and mru_class().spec_abs == pytest.approx(0.05)
    assert isinstance(mru_class("white"), WhiteMRU)


def test_600_s_run_is_fast() -> None:
    mru = mru_class("5cm-5pct")
    az = np.random.default_rng(0).standard_normal(N)
    measure(mru, az, DT, np.random.default_rng(0))
    t0 = time.perf_counter()
    for _ in range(5):
        measure(mru, az, DT, np.random.default_rng(0))
    assert (time.perf_counter() - t0) / 5 < 0.05


@pytest.mark.parametrize("changes, words", [
    ({"accel_noise": -1.0}, "accel_noise [m/s^2/sqrt(Hz)] must be in [0, 1], got -1.0"),
    ({"bias_time": 0.5}, "bias_time [s] must be in [1, 1e+06], got 0.5"),
    ({"corner_period": 2.0}, "corner_period [s] must be in [5, 100000], got 2.0"),
    ({"order": 2}, "order [-] must be an integer in [3, 6], got 2"),
    ({"latency": 0.015}, "latency [s] must be a whole number of output periods"),
    ({"rate": float("nan")}, "rate [Hz] must be a finite number"),
])
def test_bad_parameters_name_field_value_and_range(changes, words) -> None:
    with pytest.raises(HeavecompInputError, match=None) as info:
        replace(mru_class("5cm-5pct"), **changes)
    assert words in str(info.value)


def test_bad_inputs() -> None:
    with pytest.raises(HeavecompInputError, match="unknown MRU class"):
        mru_class("3cm")
    with pytest.raises(HeavecompInputError, match="dt"):
        measure(mru_class(), np.zeros(10), 0.02, np.random.default_rng(0))
    with pytest.raises(HeavecompInputError, match="rng"):
        measure(mru_class(), np.zeros(10), DT, 0)
    with pytest.raises(HeavecompInputError, match="true heave"):
        measure(mru_class("white"), np.zeros(10), DT, np.random.default_rng(0))
