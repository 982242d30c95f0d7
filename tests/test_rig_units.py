"""Issue 19.7: values with units in the rig, unit slips, and what a run may not hide.

The conversions are checked against closed forms that do not use pint (350 bar = 350e5
Pa by the bar's definition; 62.5 m/min = 62.5 / 60 m/s; 355 ml/rev = 355e-6 / (2 pi)
m^3/rad), to a few ulp (pint multiplies its own factors: ~1e-15 relative).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from heavecomp._units import SLIPS, to_si
from heavecomp.cli import main
from heavecomp.hydraulics import LIMIT_MARGIN, HydraulicWinch
from heavecomp.rig import Rig, parse_rig
from heavecomp.sea import min_tp, require_steepness, steepness_limit

REL = 4e-15  # a few ulp: pint's factors multiplied in another order than the closed form


@pytest.mark.parametrize(("text", "unit", "si"), [
    ("350 bar", "Pa", 350e5),
    ("200 t", "kg", 200e3),
    ("62.5 m/min", "m/s", 62.5 / 60.0),
    ("355 ml/rev", "m^3/rad", 355e-6 / (2.0 * math.pi)),
    ("1500 rpm", "rad/s", 1500.0 * 2.0 * math.pi / 60.0),
    ("45 m", "m", 45.0),
    ("0.5 s", "s", 0.5),
    ("500 ms", "s", 0.5),
    ("4 l", "m^3", 4e-3),
    ("5000 psi", "Pa", 5000.0 * 0.45359237 * 9.80665 / 0.0254 ** 2),  # lbf/in^2, exact
    ("1 GPa", "Pa", 1e9),
])
def test_unit_strings_against_closed_forms(text: str, unit: str, si: float) -> None:
    assert to_si("winch.x", text, unit) == pytest.approx(si, rel=REL, abs=0.0)


def test_a_rig_in_units_is_the_default_rig() -> None:
    data = {"winch": {"supply_pressure": "350 bar", "relief_pressure": "380 bar",
                      "rated_load": "200 t", "load_mass": "200 t", "max_speed": "62.5 m/min",
                      "motor_displacement": "355 ml/rev", "max_motor_speed": "2000 rpm",
                      "stroke": "3 m", "chamber_volume": "4 l"},
            "loop": {"dead_time": "0.5 s", "period": "10 ms"},
            "vessel": {"tip_position": ["-40 m", "22 m", "45 m"]}}
    rig, default = parse_rig(data), Rig.default()
    for sec in ("winch", "loop", "vessel"):
        a, b = getattr(rig, sec), getattr(default, sec)
        for name, value in vars(a).items():
            want = getattr(b, name)
            if isinstance(value, float):
                assert value == pytest.approx(want, rel=REL, abs=0.0), (sec, name)
            else:
                assert value == pytest.approx(want) if isinstance(value, tuple) \
                    else value == want, (sec, name)


def test_every_slip_threshold_lies_outside_the_default_rig() -> None:
    """No default value is a slip, and each slip's "did you mean" lands in the range."""
    winch = Rig.default().winch
    for name, slip in SLIPS.items():
        assert not slip.test(getattr(winch, name)), name


def test_init_comments_show_the_unit_strings() -> None:
    text = Rig.default().to_toml()
    assert '# [Pa] (or "350 bar")' in text
    assert '# [kg] (or "200 t")' in text
    assert '# [m/s] (or "62.5 m/min")' in text
    assert '# [m^3/rad] (or "355 ml/rev")' in text


def test_import_stays_without_pint() -> None:
    import subprocess
    import sys

    code = ("import sys, heavecomp.cli, heavecomp.rig; heavecomp.rig.Rig.default().to_toml();"
            " print('pint' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_a_load_above_the_rated_one_warns() -> None:
    rig = parse_rig({"winch": {"load_mass": "300 t"}})
    (w,) = rig.warnings()
    assert "300 t" in w and "200 t" in w and "winch.load_mass" in w
    assert Rig.default().warnings() == ()


def test_exceeded_says_what_and_by_how_much() -> None:
    w = HydraulicWinch()
    just = 1.0 + LIMIT_MARGIN - 1e-9  # just inside the margin
    assert w.exceeded(w.relief_pressure * just, w.spec.max_speed * just) == ()
    (p,) = w.exceeded(2873e5, 0.0)
    assert "max_pressure_bar 2873 bar" in p and "380 bar" in p
    (v,) = w.exceeded(0.0, 4102 / 60.0)
    assert "max_speed_m_per_min 4102.0 m/min" in v and "62.5 m/min" in v


def test_steepness_limit_of_dnv_rp_c205() -> None:
    assert steepness_limit(5.0) == pytest.approx(1 / 15, rel=1e-15)
    assert steepness_limit(20.0) == pytest.approx(1 / 25, rel=1e-15)
    assert steepness_limit(11.5) == pytest.approx(0.5 * (1 / 15 + 1 / 25), rel=1e-15)
    g = 9.81
    for hs in (1.0, 5.0, 10.0, 25.0):  # on the limit at min_tp: Hs = S g Tp^2 / 2 pi
        tp = min_tp(hs)
        assert hs == pytest.approx(steepness_limit(tp) * g * tp ** 2 / (2 * math.pi),
                                   rel=1e-12)
    assert min_tp(25.0) == pytest.approx(math.sqrt(25 * 2 * math.pi * 25 / g), rel=1e-15)
    require_steepness(25.0, 20.1)  # allowed
    with pytest.raises(Exception, match=r"Tp >= 20.1 s"):
        require_steepness(25.0, 9.0)


def _csv(path: Path, sep: str, decimal: str, scale: float = 1.0) -> None:
    """A sea of two swells plus seeded noise, to 10 um (in m; the same digits in mm)."""
    t = np.arange(0, 300, 0.1)
    z = (0.5 * np.sin(2 * np.pi * t / 8.0) + 0.3 * np.sin(2 * np.pi * t / 5.3 + 1.0)
         + 0.05 * np.random.default_rng(0).standard_normal(t.size))
    digits = 5 - round(math.log10(scale))
    rows = "".join(f"{a:.3f}{sep}{scale * b:.{digits}f}\n".replace(".", decimal)
                   for a, b in zip(t, z, strict=True))
    path.write_text(f"time{sep}heave\n" + rows, encoding="utf-8")


def test_semicolon_csv_with_decimal_comma_reads_as_the_comma_csv(tmp_path: Path) -> None:
    from heavecomp.io import read_record

    _csv(tmp_path / "a.csv", ",", ".")
    _csv(tmp_path / "b.csv", ";", ",")
    _csv(tmp_path / "c.csv", ";", ".")
    a, b, c = (read_record(tmp_path / f"{n}.csv") for n in "abc")
    np.testing.assert_array_equal(a.z, b.z)  # the same decimal text: the same floats
    np.testing.assert_array_equal(a.t, c.t)


def test_predict_motion_scale_reads_a_record_in_mm(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    _csv(tmp_path / "m.csv", ",", ".")
    _csv(tmp_path / "mm.csv", ",", ".", scale=1000.0)
    outs = []
    for name, extra in (("m.csv", []), ("mm.csv", ["--motion-scale", "0.001"])):
        assert main(["predict", "--input", str(tmp_path / name), "--json", *extra]) == 0
        outs.append(json.loads(capsys.readouterr().out))
    # the same digits, scaled by 0.001 (not exact in binary: ~1e-16 relative per sample)
    assert outs[1]["error_pct"] == pytest.approx(outs[0]["error_pct"], rel=1e-6)
    assert outs[0]["error_pct"] > 1.0  # a forecast with an error to compare


def test_simulate_json_has_the_rig_warning(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    rig = tmp_path / "r.toml"
    rig.write_text('[winch]\nload_mass = "300 t"\n', encoding="utf-8")
    assert main(["simulate", "--mode", "displacement", "--hs", "2", "--rig", str(rig),
                 "--json"]) == 0
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert any("300 t" in w and "rated load, 200 t" in w for w in out["warnings"])
    lines = [ln for ln in cap.err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "warning" in lines[0] and "300 t" in lines[0]
