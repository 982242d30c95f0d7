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


def test_default_vessel_and_tip_transfer():
    v = CraneVessel.default()
    assert v.mass == pytest.approx(1025.0 * v.length * v.beam * v.draft)
    x, y, _ = v.tip_position
    w = np.linspace(0.2, 2.5, 57)
    for beta in (HEADING_150, math.radians(210.0), 0.3):
        heave, roll, pitch = v.raos.interpolate(w, beta)
        np.testing.assert_allclose(v.tip_transfer(w, beta), heave + y * roll - x * pitch)
        parts = v.tip_transfer_components(w, beta)
        np.testing.assert_allclose(parts[1], y * roll)
        np.testing.assert_allclose(parts[2], -x * pitch)
        np.testing.assert_allclose(sum(parts), v.tip_transfer(w, beta))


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


@pytest.mark.parametrize("hs,tp", AHC_BENCH_SEAS)
def test_crane_tip_motion_in_ahc_bench_seas(hs, tp):
    v = CraneVessel.default()
    hs_tip, vs_tip = tip_significant(v, hs, tp)
    print(f"Hs={hs} Tp={tp}: tip Hs={hs_tip:.3f} m ({hs_tip / hs:.2f} Hs), "
          f"significant velocity {vs_tip:.3f} m/s")
    # A 120 m barge filters short waves: at Tp = 5.5 s (wavelength 47 m, 0.4 L) the crane tip
    # moves only ~0.1 Hs; from Tp = 6.5 s on it is between 0.2 and 1.5 Hs.
    assert (0.2 if tp >= 6.5 else 0.05) * hs < hs_tip < 1.5 * hs
    # Velocity: 4 sqrt(m2) = Hs_tip * (mean zero-crossing frequency 0.6..1.2 rad/s).
    assert 0.5 * hs_tip < vs_tip < 1.2 * hs_tip


def test_crane_tip_motion_grows_with_the_sea_and_fits_the_winch():
    v = CraneVessel.default()
    stats = [tip_significant(v, hs, tp) for hs, tp in AHC_BENCH_SEAS]
    ratios = [s[0] / hs for s, (hs, _) in zip(stats, AHC_BENCH_SEAS, strict=True)]
    assert np.all(np.diff(ratios) > 0)  # longer waves, larger response per metre of wave
    hs_tip, vs_tip = stats[-1]  # Hs = 3 m, Tp = 9 s: stresses the +-3 m, 1.04 m/s winch
    assert hs_tip / 2 < 1.5 and vs_tip / 2 < 1.0


def test_jonswap_helper_normalisation():
    w = np.linspace(0.05, 4.0, 4000)
    assert 4 * math.sqrt(np.trapezoid(jonswap(w, 2.0, 8.0), w)) == pytest.approx(2.0)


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
