"""Tests of heavecomp.vessel: the shipped BEM RAO table, interpolation, CSV I/O, crane tip."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heavecomp._validation import HeavecompInputError
from heavecomp.vessel import (
    RAO_COLUMNS,
    CraneVessel,
    RAOTable,
    default_rao_table,
    load_rao_csv,
    parametric_rao,
)

G = 9.81
HEADING_150 = math.radians(150.0)
AHC_BENCH_SEAS = [(0.5, 5.5), (1.0, 6.5), (1.25, 7.0), (2.0, 8.0), (2.5, 8.5), (3.0, 9.0)]


def jonswap(omega: np.ndarray, hs: float, tp: float, gamma: float = 3.3) -> np.ndarray:
    """JONSWAP spectrum [m^2 s/rad], sigma 0.07/0.09, scaled so that m0 = Hs^2 / 16."""
    wp = 2.0 * math.pi / tp
    w = np.maximum(omega, 1e-9)
    sigma = np.where(w <= wp, 0.07, 0.09)
    shape = w**-5 * np.exp(-1.25 * (wp / w) ** 4) * gamma ** np.exp(-((w - wp) ** 2)
                                                                   / (2 * sigma**2 * wp**2))
    shape = np.where(omega > 0, shape, 0.0)
    return shape * (hs**2 / 16.0) / np.trapezoid(shape, omega)


def tip_significant(vessel: CraneVessel, hs: float, tp: float, heading: float = HEADING_150):
    """Significant crane-tip motion 4 sqrt(m0) [m] and velocity 4 sqrt(m2) [m/s]."""
    w = np.linspace(0.05, 4.0, 4000)
    s = jonswap(w, hs, tp)
    h2 = np.abs(vessel.tip_transfer(w, heading)) ** 2
    return 4.0 * math.sqrt(np.trapezoid(h2 * s, w)), 4.0 * math.sqrt(np.trapezoid(w**2 * h2 * s, w))


def small_table(**overrides) -> dict:
    omega = np.array([0.2, 0.5, 1.0, 2.0])
    heading = np.radians([0.0, 90.0, 180.0])
    rng = np.random.default_rng(7)
    shape = (heading.size, omega.size)

    def cplx():
        return rng.normal(size=shape) + 1j * rng.normal(size=shape)

    kw = dict(omega=omega, heading=heading, heave=cplx(), roll=cplx(), pitch=cplx(),
              provenance="test")
    kw.update(overrides)
    return kw


def write_csv(path, table: RAOTable, comment: str = "# a test table") -> None:
    lines = [comment, ",".join(RAO_COLUMNS)]
    for ih, hdg in enumerate(np.degrees(table.heading)):
        for iw, w in enumerate(table.omega):
            vals = [w, hdg]
            for arr in (table.heave, table.roll, table.pitch):
                vals += [arr[ih, iw].real, arr[ih, iw].imag]
            lines.append(",".join(repr(float(v)) for v in vals))
    path.write_text("\n".join(lines) + "\n")


# --- the shipped table -------------------------------------------------------------------------


def test_default_table_is_finite_and_covers_the_grid():
    t = default_rao_table()
    assert t.omega[0] == pytest.approx(0.15) and t.omega[-1] == pytest.approx(3.0)
    assert t.omega.size >= 50
    assert np.degrees(t.heading) == pytest.approx(np.arange(0.0, 181.0, 15.0))
    for arr in (t.heave, t.roll, t.pitch):
        assert arr.shape == (t.heading.size, t.omega.size)
        assert np.all(np.isfinite(arr.view(float)))
    assert "capytaine" in t.provenance and "phase_convention" in t.provenance


def test_default_table_long_and_short_wave_limits():
    t = default_rao_table()
    assert np.abs(t.heave[:, 0] - 1.0).max() < 0.05  # long waves: heave follows the surface
    assert np.abs(t.heave[:, -1]).max() < 0.05  # short waves: no heave
    k0 = t.omega[0] ** 2 / G
    head, beam = t.heading.size - 1, int(np.argmin(abs(t.heading - math.pi / 2)))
    # Long waves: pitch = -d eta/dx = +i k cos(beta), roll = d eta/dy = -i k sin(beta).
    assert t.pitch[head, 0] / (1j * k0 * math.cos(t.heading[head])) == pytest.approx(1, abs=0.1)
    assert t.roll[beam, 0] / (-1j * k0 * math.sin(t.heading[beam])) == pytest.approx(1, abs=0.1)
    assert np.abs(t.roll[0]).max() < 1e-6 and np.abs(t.roll[-1]).max() < 1e-6  # no roll fore-aft


def test_mirroring_and_table_nodes():
    t = default_rao_table()
    w = np.linspace(0.1, 3.5, 200)
    for deg in (20.0, 90.0, 150.0, 172.5):
        b = math.radians(deg)
        h1, r1, p1 = t.interpolate(w, b)
        h2, r2, p2 = t.interpolate(w, 2 * math.pi - b)
        np.testing.assert_allclose(h2, h1, atol=1e-12)
        np.testing.assert_allclose(r2, -r1, atol=1e-12)
        np.testing.assert_allclose(p2, p1, atol=1e-12)
    h, r, p = t.interpolate(t.omega, t.heading[10])
    np.testing.assert_allclose(h, t.heave[10], atol=1e-12)
    np.testing.assert_allclose(r, t.roll[10], atol=1e-12)
    np.testing.assert_allclose(p, t.pitch[10], atol=1e-12)


def test_interpolation_rules():
    t = RAOTable(**small_table())
    mid = 0.5 * (t.heading[0] + t.heading[1])
    h, r, p = t.interpolate(t.omega, mid)
    np.testing.assert_allclose(h, 0.5 * (t.heave[0] + t.heave[1]))
    h, _, _ = t.interpolate(np.array([0.35]), t.heading[2])
    assert h[0] == pytest.approx(0.5 * (t.heave[2, 0] + t.heave[2, 1]))
    h, r, p = t.interpolate(np.array([0.0, 0.1, 2.5, 10.0]), t.heading[1])
    assert h[0] == h[1] == t.heave[1, 0]  # held below omega[0]
    assert h[2] == 0 and r[3] == 0 and p[3] == 0  # zero above omega[-1]
    h_neg, _, _ = t.interpolate(t.omega, -t.heading[1])  # -beta == 2 pi - beta
    np.testing.assert_allclose(h_neg, t.heave[1], atol=1e-12)


# --- crane tip ---------------------------------------------------------------------------------


def test_default_vessel_particulars():
    v = CraneVessel.default()
    # a wall-sided box barge: the displacement is rho L B T (block coefficient 1)
    assert v.mass == pytest.approx(1025.0 * v.length * v.beam * v.draft)


def test_tip_transfer_from_a_finite_rigid_body_rotation():
    """H_P against the displacement of P computed from first principles.

    A regular wave of small amplitude a gives heave(t), roll(t), pitch(t) =
    Re(RAO a e^{i w t}) at the interpolated RAOs. P is moved as a rigid body: heave along
    z plus the exact rotation (scipy, rotation vector (roll, pitch, 0), right-handed about
    x forward / y to port as the module defines roll and pitch) of r_P about the origin.
    The complex amplitude of z_P(t) / a, from the N-point DFT at w over one period, must
    be H_P, and the motion under each DOF alone must be that DOF's part.

    Error budget: the rotation's terms of order theta^2 only have frequencies 0 and 2w,
    which the N-point DFT at w (N >= 4) removes exactly; the theta^3 remainder is below
    |theta|^3 |r_P| / 6, i.e. below 2 max|theta|^3 |r_P| / (6 a) in H_P. Each sample of
    z_P rounds by a few ulp of |r_P| (~1e-15 |r_P|; 1e-12 of H_P observed): 1e-14 |r_P| / a.
    """
    from scipy.spatial.transform import Rotation

    v = CraneVessel.default()
    r_p = np.array(v.tip_position)
    n, a = 64, 1e-3  # samples per period; wave amplitude [m]: angles ~1e-4 rad at most
    rot = np.exp(2j * math.pi * np.arange(n) / n)  # e^{i w t_k} over one period
    zero = np.zeros(n)

    def amplitude(z):
        """Complex amplitude at w of z(t_k), per metre of wave."""
        return 2.0 / n * np.sum(z * np.conj(rot)) / a

    def lift(roll_t, pitch_t):
        """Exact vertical displacement of P under the rotation vector (roll, pitch, 0)."""
        rotvec = np.column_stack([roll_t, pitch_t, zero])
        return Rotation.from_rotvec(rotvec).apply(r_p)[:, 2] - r_p[2]

    w = np.linspace(0.2, 2.5, 24)
    largest = 0.0
    for beta in (HEADING_150, math.radians(210.0), 0.3, math.pi / 2):
        raos = v.raos.interpolate(w, beta)
        expected = v.tip_transfer(w, beta)
        parts = v.tip_transfer_components(w, beta)
        for i in range(w.size):
            h_t, r_t, p_t = (np.real(x[i] * a * rot) for x in raos)
            theta = float(np.max(np.hypot(r_t, p_t)))
            tol = (2 * theta**3 / 6 + 1e-14) * np.linalg.norm(r_p) / a
            err = abs(amplitude(h_t + lift(r_t, p_t)) - expected[i])
            assert err <= tol, (beta, w[i], err, tol)
            largest = max(largest, abs(expected[i]))
            assert abs(amplitude(h_t) - parts[0][i]) <= 1e-12  # heave: a translation
            assert abs(amplitude(lift(r_t, zero)) - parts[1][i]) <= tol
            assert abs(amplitude(lift(zero, p_t)) - parts[2][i]) <= tol
    assert largest > 0.5  # the tip really moves: the check is not of zeros


def test_tip_rigid_rotation_signs():
    """Pure roll of +1 rad/m lifts a port point (y > 0); pure pitch lifts an aft point."""
    omega, heading = np.array([0.5, 1.0]), np.radians([0.0, 180.0])
    zeros = np.zeros((2, 2), dtype=complex)
    ones = np.ones((2, 2), dtype=complex)
    roll_only = RAOTable(omega, heading, zeros, ones, zeros)
    pitch_only = RAOTable(omega, heading, zeros, zeros, ones)
    kw = dict(name="t", length=100.0, beam=30.0, draft=5.0, mass=1e7, tip_position=(-40, 22, 45))
    assert CraneVessel(raos=roll_only, **kw).tip_transfer(0.7, 0.0) == pytest.approx(22.0)
    assert CraneVessel(raos=pitch_only, **kw).tip_transfer(0.7, 0.0) == pytest.approx(40.0)


def test_vessel_validation():
    kw = dict(name="t", length=100.0, beam=30.0, draft=5.0, mass=1e7, tip_position=(0, 0, 0),
              raos=RAOTable(**small_table()))
    with pytest.raises(HeavecompInputError, match="length"):
        CraneVessel(**{**kw, "length": -1.0})
    with pytest.raises(HeavecompInputError, match="tip_position"):
        CraneVessel(**{**kw, "tip_position": (1.0, 2.0)})


def _sample_variance_sd(omega: np.ndarray, amp2: np.ndarray, duration: float) -> float:
    """sd of the time-mean of x^2 over [0, T] for x = sum a_i cos(w_i t + phi_i), fixed a_i.

    With independent uniform phases, x^2 averaged over T deviates from sum a^2/2 by the
    cross terms; the mean of cos(u t + psi) over T has variance sinc^2(u T/2)/2, so
    Var = sum_{i<j} a_i^2 a_j^2 [sinc^2((w_i-w_j)T/2) + sinc^2((w_i+w_j)T/2)]/2
    + sum_i (a_i^2/2)^2 sinc^2(w_i T)/2 (as in test_sea.test_elevation_round_trip_hs).
    """
    def sinc2(u):
        return np.sinc(u / np.pi) ** 2

    d, s_ = omega[:, None] - omega, omega[:, None] + omega
    pair = np.outer(amp2, amp2) * 0.5 * (sinc2(d * duration / 2) + sinc2(s_ * duration / 2))
    np.fill_diagonal(pair, 0.0)
    var = 0.5 * pair.sum() + np.sum((amp2 / 2) ** 2 * 0.5 * sinc2(omega * duration))
    return math.sqrt(var)


@pytest.mark.parametrize("hs,tp", AHC_BENCH_SEAS)
def test_crane_tip_significant_height_of_the_synthesised_motion(hs, tp):
    """4 std of the simulated crane-tip motion (and speed) against the tip spectrum's moments.

    Expectation: m0 = int |H_P|^2 S dw (and m2 = int w^2 |H_P|^2 S dw) of
    signals.tip_spectrum, integrated over the band that wave_components covers,
    [max(0.3 w_p, 0.05), 4 w_p] (outside it |H_P|^2 S holds < 1e-6 of m0, asserted).
    Two random effects separate the 3 h series from it, both computed here:

    * frequencies: each of the N components is drawn uniformly in its bin of width dw,
      so sum a_i^2/2 = sum S_P(w_i) dw is a stratified Monte Carlo integral: unbiased,
      variance dw^2 sum_i Var_bin(S_P) (from 64 sub-points per bin), ~0.6-1.2 % of m0
      for N = 300;
    * record length: for those amplitudes, the 3 h sample variance scatters around
      sum a^2/2 by the cross terms of :func:`_sample_variance_sd`, 0.4-0.9 % of m0.

    (The sample mean removed by np.std is ~sinc(w T/2) ~ 1e-3 of a component: nothing.)
    Each leg is asserted at 4 sigma, and the end-to-end 4 std vs 4 sqrt(m0) at 4 sigma of
    both together (the relative sd of Hs is half that of m0).
    """
    from heavecomp.sea import SeaState, synthesize
    from heavecomp.simulation import signals

    v = CraneVessel.default()
    sea = SeaState(hs, tp, heading=HEADING_150)
    lo, hi = max(0.3 * sea.omega_p, 0.05), 4.0 * sea.omega_p
    n = signals.N_COMPONENTS
    dw, sub = (hi - lo) / n, 64
    w_sub = lo + (np.arange(n * sub) + 0.5) * (dw / sub)  # midpoints, 64 per bin
    s_p = signals.tip_spectrum(sea, v, w_sub).reshape(n, sub)
    w_full = np.linspace(1e-3, 40.0 * sea.omega_p, 400_001)
    m0_all = np.trapezoid(signals.tip_spectrum(sea, v, w_full), w_full)

    omega, c, _ = signals.tip_components(sea, 0, v)
    assert omega.size == n and np.all(np.diff(omega) > 0)
    dt, duration = 0.1, 3 * 3600.0
    for d, weight in ((0, np.ones((n, sub))), (1, w_sub.reshape(n, sub) ** 2)):
        f = s_p * weight  # |H_P|^2 S, then w^2 |H_P|^2 S
        moment = float(np.sum(f.mean(axis=1)) * dw)
        sd_freq = dw * math.sqrt(float(np.sum(f.var(axis=1)))) / moment
        amp2 = np.abs(c) ** 2 * omega ** (2 * d)
        sd_rec = _sample_variance_sd(omega, amp2, duration) / (0.5 * amp2.sum())
        series = synthesize(omega, c, 0.0, dt, int(duration / dt), derivative=d)
        var = float(np.var(series))
        print(f"Hs {hs} Tp {tp} d={d}: 4 sqrt(m) {4 * math.sqrt(moment):.4f}, "
              f"4 std {4 * math.sqrt(var):.4f}; sd {sd_freq:.4f} (freq) {sd_rec:.4f} (record)")
        assert 0.5 * amp2.sum() == pytest.approx(moment, rel=4 * sd_freq)
        assert var == pytest.approx(0.5 * amp2.sum(), rel=4 * sd_rec)
        sd_hs = 0.5 * math.hypot(sd_freq, sd_rec)
        assert math.sqrt(var) == pytest.approx(math.sqrt(moment), rel=4 * sd_hs)
        if d == 0:
            assert abs(m0_all - moment) < 1e-6 * m0_all  # the band holds all of m0


def test_crane_tip_motion_grows_with_the_sea_and_fits_the_winch():
    v = CraneVessel.default()
    stats = [tip_significant(v, hs, tp) for hs, tp in AHC_BENCH_SEAS]
    ratios = [s[0] / hs for s, (hs, _) in zip(stats, AHC_BENCH_SEAS, strict=True)]
    assert np.all(np.diff(ratios) > 0)  # longer waves, larger response per metre of wave
    hs_tip, vs_tip = stats[-1]  # Hs = 3 m, Tp = 9 s: stresses the +-3 m, 1.04 m/s winch
    assert hs_tip / 2 < 1.5 and vs_tip / 2 < 1.0


def test_jonswap_helper_against_heavecomp_sea():
    """The test's own JONSWAP against heavecomp.sea.jonswap (normalised on (0, 40 w_p]).

    The helper normalises to Hs^2/16 on its grid 0.05..4 rad/s, so it is the full
    spectrum divided by the share of m0 inside the grid. Below 0.05 rad/s S is 0 (to
    float64); above 4 rad/s (> 3.5 w_p here) the peak factor is exactly 1, so the tail is
    A times the PM tail, whose share has the closed form 1 - exp(-1.25 (w_p / 4)^4)
    (the PM distribution function), A = jonswap / pierson_moskowitz off the peak. What is
    left is the helper's trapezoid error on h = 1e-3 rad/s: end terms h^2/12 |S'| ~ 1e-10
    and the kink in sigma at w_p ~ h^3 |jump S''| / 12 ~ 1e-7 of m0: 1e-6.
    """
    from heavecomp import sea

    w = np.linspace(0.05, 4.0, 4000)
    for hs, tp in ((2.0, 8.0), (0.5, 5.5), (3.0, 9.0)):
        wp = 2 * math.pi / tp
        ref = sea.jonswap(w, hs, tp)
        a = float(sea.jonswap(np.array([4.0]), hs, tp)[0]
                  / sea.pierson_moskowitz(np.array([4.0]), hs, tp)[0])
        inside = 1.0 - a * (1.0 - math.exp(-1.25 * (wp / 4.0) ** 4))
        ok = ref > 1e-12 * ref.max()  # away from the underflowing low end
        np.testing.assert_allclose(jonswap(w, hs, tp)[ok], ref[ok] / inside, rtol=1e-6)


# --- parametric RAO ----------------------------------------------------------------------------


def test_parametric_rao_closed_form():
    beta = math.radians(150.0)
    kw = dict(heave_period=8.0, roll_period=10.0, pitch_period=7.0,
              heave_damping=0.2, roll_damping=0.1, pitch_damping=0.25)
    wh, wr, wp = (2 * math.pi / kw[f"{n}_period"] for n in ("heave", "roll", "pitch"))
    h, _, _ = parametric_rao(wh, beta, **kw)
    assert h == pytest.approx(-1j / (2 * 0.2))  # |H| = 1 / (2 zeta), 90 deg lag
    _, r, _ = parametric_rao(wr, beta, **kw)
    assert abs(r) == pytest.approx(wr**2 / G * math.sin(beta) / (2 * 0.1))
    _, _, p = parametric_rao(wp, beta, **kw)
    assert abs(p) == pytest.approx(wp**2 / G * abs(math.cos(beta)) / (2 * 0.25))
    h, r, p = parametric_rao(np.array([1e-5]), beta, **kw)
    k = 1e-10 / G
    assert h[0] == pytest.approx(1.0, abs=1e-5)
    assert r[0] == pytest.approx(-1j * k * math.sin(beta), rel=1e-4)
    assert p[0] == pytest.approx(1j * k * math.cos(beta), rel=1e-4)
    h_d, _, _ = parametric_rao(np.array([1.0]), beta, draft=6.0, **kw)
    h_0, _, _ = parametric_rao(np.array([1.0]), beta, **kw)
    assert h_d[0] == pytest.approx(h_0[0] * math.exp(-6.0 / G))
    with pytest.raises(HeavecompInputError, match="roll_damping"):
        parametric_rao(1.0, beta, roll_damping=0.0)


# --- CSV I/O -----------------------------------------------------------------------------------


def test_csv_round_trip_is_exact(tmp_path):
    t = RAOTable(**small_table())
    path = tmp_path / "raos.csv"
    write_csv(path, t)
    back = load_rao_csv(path)
    np.testing.assert_array_equal(back.omega, t.omega)
    np.testing.assert_array_equal(back.heading, t.heading)
    for name in ("heave", "roll", "pitch"):
        np.testing.assert_array_equal(getattr(back, name), getattr(t, name))
    assert back.provenance == "a test table"


def test_csv_rows_in_any_order(tmp_path):
    t = RAOTable(**small_table())
    path = tmp_path / "raos.csv"
    write_csv(path, t)
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:2] + lines[:1:-1]) + "\n")  # data rows reversed
    np.testing.assert_array_equal(load_rao_csv(path).roll, t.roll)


def test_csv_errors(tmp_path):
    t = RAOTable(**small_table())
    good = tmp_path / "good.csv"
    write_csv(good, t)
    lines = good.read_text().splitlines()

    with pytest.raises(HeavecompInputError, match="not found"):
        load_rao_csv(tmp_path / "nope.csv")

    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join([lines[1].replace(",pitch_im", "")] + lines[2:]) + "\n")
    with pytest.raises(HeavecompInputError, match="pitch_im"):
        load_rao_csv(bad)

    fields = lines[3].split(",")
    fields[4] = "nan"
    bad.write_text("\n".join(lines[:3] + [",".join(fields)] + lines[4:]) + "\n")
    with pytest.raises(HeavecompInputError, match="line 4: NaN"):
        load_rao_csv(bad)

    fields[4] = "abc"
    bad.write_text("\n".join(lines[:3] + [",".join(fields)] + lines[4:]) + "\n")
    with pytest.raises(HeavecompInputError, match="line 4"):
        load_rao_csv(bad)

    bad.write_text("\n".join(lines[:-1]) + "\n")  # one (heading, omega) pair missing
    with pytest.raises(HeavecompInputError, match="not a full grid"):
        load_rao_csv(bad)

    bad.write_text("\n".join(line for line in lines if ",180.0," not in line) + "\n")
    with pytest.raises(HeavecompInputError, match="0 to 180 deg"):
        load_rao_csv(bad)


def test_table_validation():
    kw = small_table()
    with pytest.raises(HeavecompInputError, match="shape"):
        RAOTable(**{**kw, "heave": kw["heave"][:, :2]})
    bad = kw["roll"].copy()
    bad[1, 1] = np.nan
    with pytest.raises(HeavecompInputError, match="NaN"):
        RAOTable(**{**kw, "roll": bad})
    with pytest.raises(HeavecompInputError, match="increasing"):
        RAOTable(**{**kw, "omega": kw["omega"][::-1]})
    t = RAOTable(**kw)
    with pytest.raises(ValueError):
        t.heave[0, 0] = 0.0  # arrays are read-only
