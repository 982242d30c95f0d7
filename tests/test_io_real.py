"""Reading measured heave records: the shared real files, generic CSV, and bad input.

The real files live in ``shared/data/real`` beside the repository (CI clones the
repository next to a copy of ``shared/``); tests that need them are skipped with
a reason when they are absent. Small synthetic files in the same formats test
the reader rules everywhere.
"""

from __future__ import annotations

import sys
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

from heavecomp._validation import HeavecompInputError
from heavecomp.io import (
    HeaveRecord,
    read_cdip_nc,
    read_heave_csv,
    read_record,
    read_spotter_csv,
)

REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"
CDIP = REAL / "cdip067_20220102.nc"
SPOTTER = REAL / "spotter30857c_FLT.csv"

needs_cdip = pytest.mark.skipif(
    not CDIP.is_file(), reason=f"shared real data file {CDIP} is not present"
)
needs_spotter = pytest.mark.skipif(
    not SPOTTER.is_file(), reason=f"shared real data file {SPOTTER} is not present"
)


def _h5py():
    return pytest.importorskip("h5py", reason='h5py is needed: pip install "heavecomp[data]"')


# --- the shared CDIP file -------------------------------------------------
@pytest.fixture(scope="module")
def cdip() -> HeaveRecord:
    if not CDIP.is_file():
        pytest.skip(f"shared real data file {CDIP} is not present")
    _h5py()
    return read_record(CDIP)


@needs_cdip
def test_cdip_rate_time_and_gaps(cdip: HeaveRecord) -> None:
    assert cdip.sample_rate_hz == pytest.approx(1.28, abs=1e-9)
    assert cdip.dt == pytest.approx(0.78125, abs=1e-12)
    assert len(cdip) == 29696
    # XYZ/t is "nanoseconds since 2022-01-02 00:00:00.763061656": epoch seconds here
    t0 = datetime(2022, 1, 2, tzinfo=UTC).timestamp() + 0.763061656
    assert cdip.t[0] == pytest.approx(t0, abs=1e-6)
    assert np.diff(cdip.t) == pytest.approx(0.78125, abs=1e-6)
    # four runs of FlagPrimary = 9 (missing), 11095 samples in all
    assert cdip.gaps == 4
    assert cdip.n_missing == 11095
    lengths = [(b - a) * cdip.dt for a, b in cdip.segments()]
    assert lengths == pytest.approx([132.03125, 3600.0, 7200.0, 3600.0])
    assert cdip.segments(1000.0) == [(2473, 7081), (9385, 18601), (23209, 27817)]


@needs_cdip
def test_cdip_fill_values_never_data_and_plausible_heave(cdip: HeaveRecord) -> None:
    z = cdip.z[~np.isnan(cdip.z)]
    assert z.size == 29696 - 11095
    assert np.all(np.abs(z) < 5.0)  # -999.99 fill never appears; metres, not cm
    assert not np.any(np.isclose(cdip.z, -999.99))
    # Hm0 about 1.8 m => std about Hm0 / 4 = 0.45 m
    assert 0.40 < float(np.std(z)) < 0.50
    assert 4.0 * float(np.std(z)) == pytest.approx(1.8, rel=0.1)
    assert abs(float(np.mean(z))) < 0.02  # zero-mean displacement
    notes = " ".join(cdip.notes)
    for needle in ("CDIP", "FlagPrimary 9", "-999.99", "nanoseconds since", "1.28 Hz", "4 gap"):
        assert needle in notes, (needle, cdip.notes)


@needs_cdip
def test_cdip_direct_reader_matches_dispatch(cdip: HeaveRecord) -> None:
    _h5py()
    direct = read_cdip_nc(CDIP)
    np.testing.assert_array_equal(direct.t, cdip.t)
    np.testing.assert_array_equal(direct.z, cdip.z)
    assert direct.notes == cdip.notes


# --- the shared Spotter file ----------------------------------------------
@pytest.fixture(scope="module")
def spotter() -> HeaveRecord:
    if not SPOTTER.is_file():
        pytest.skip(f"shared real data file {SPOTTER} is not present")
    return read_record(SPOTTER)


@needs_spotter
def test_spotter_startup_dropped(spotter: HeaveRecord) -> None:
    # 34815 data rows; rows 1-1791 are start-up: 26 power-up 'I' rows, 1747 rows
    # logged before the filter restart at deployment, 18 'I' rows of the restart
    assert len(spotter) == 34815 - 1791
    # the first kept row is data row 1792 (file line 1793), the first after the I rows
    assert spotter.t[0] == pytest.approx(1736538977.60, abs=1e-6)
    assert any("1791 start-up row(s) dropped" in n for n in spotter.notes), spotter.notes
    # nothing of the restart transient's zeroed output is left
    assert spotter.z[0] != 0.0


@needs_spotter
def test_spotter_rate_units_and_gaps(spotter: HeaveRecord) -> None:
    assert spotter.sample_rate_hz == pytest.approx(2.5, abs=1e-9)
    assert spotter.dt == 0.4
    assert np.diff(spotter.t) == pytest.approx(0.4, abs=0.011)  # native, not resampled
    assert spotter.gaps == 0 and spotter.n_missing == 0
    z = spotter.z
    assert np.all(np.abs(z) < 5.0)  # metres (outz is in mm)
    assert 0.1 < float(np.std(z)) < 0.3  # short wind sea, Hm0 about 0.75 m
    assert abs(float(np.mean(z))) < 0.01
    notes = " ".join(spotter.notes)
    assert "outz(mm) / 1000" in notes and "2.5 Hz" in notes and "not resampled" in notes


# --- synthetic files in the instrument formats ----------------------------
def _write_cdip(path: Path, z: np.ndarray, flags: np.ndarray, rate: float = 1.28) -> None:
    h5py = _h5py()
    with h5py.File(path, "w") as f:
        g = f.create_group("XYZ")
        g["z"] = z.astype(np.float32)
        g["FlagPrimary"] = flags.astype(np.uint8)
        t = (np.arange(z.size) * 1e9 / rate).astype(np.int64)
        g["t"] = t
        g["t"].attrs["units"] = np.bytes_(b"nanoseconds since 2022-01-02 00:00:00.5")
        g["SampleRate"] = np.float32(rate)


def test_cdip_reader_rules_on_a_small_file(tmp_path: Path) -> None:
    n = 400
    z = 0.5 * np.sin(np.arange(n) * 0.3)
    flags = np.full(n, 1)
    z[100:110], flags[100:110] = -999.99, 9  # filled and flagged missing
    flags[200] = 4  # failed QC
    z[300] = -999.99  # fill value without a flag
    path = tmp_path / "x.nc"
    _write_cdip(path, z, flags)
    rec = read_record(path)
    assert rec.dt == 1 / 1.28 and rec.sample_rate_hz == 1.28
    assert rec.n_missing == 12 and rec.gaps == 3
    assert np.all(np.isnan(rec.z[100:110])) and np.isnan(rec.z[200]) and np.isnan(rec.z[300])
    assert np.nanmin(rec.z) > -1.0
    assert rec.t[0] == pytest.approx(datetime(2022, 1, 2, tzinfo=UTC).timestamp() + 0.5)
    notes = " ".join(rec.notes)
    assert "10 flagged missing" in notes and "1 flagged bad" in notes and "unflagged" in notes


def test_cdip_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    h5py = _h5py()
    junk = tmp_path / "junk.nc"
    junk.write_bytes(b"this is not HDF5 at all\n")
    with pytest.raises(HeavecompInputError, match="not a netCDF4/HDF5"):
        read_record(junk)
    with pytest.raises(HeavecompInputError, match="not a readable netCDF4/HDF5"):
        read_cdip_nc(junk)
    nc3 = tmp_path / "classic.nc"
    nc3.write_bytes(b"CDF\x01" + b"\0" * 32)
    with pytest.raises(HeavecompInputError, match="netCDF3"):
        read_record(nc3)
    other = tmp_path / "other.nc"
    with h5py.File(other, "w") as f:
        f["foo"] = np.zeros(3)
    with pytest.raises(HeavecompInputError, match="XYZ/z"):
        read_record(other)
    empty = tmp_path / "allmissing.nc"
    _write_cdip(empty, np.full(50, -999.99), np.full(50, 9))
    with pytest.raises(HeavecompInputError, match="no usable data"):
        read_record(empty)
    with pytest.raises(HeavecompInputError, match="not found"):
        read_cdip_nc(tmp_path / "nope.nc")
    # without h5py: a one-line error that says how to install it
    monkeypatch.setitem(sys.modules, "h5py", None)
    with pytest.raises(HeavecompInputError, match=r'pip install "heavecomp\[data\]"'):
        read_record(empty)


_SPOT_HDR = "millis,GPS_Epoch_Time(s),outx(mm),outy(mm),outz(mm)\n"


def _spot_rows(t0: float, n: int, ms0: int, flag: str = "", zero_first: bool = False,
               amp: float = 300.0) -> list[str]:
    rows = []
    for i in range(n):
        z = 0.0 if (zero_first and i == 0) else amp * np.sin(0.7 * (t0 + 0.4 * i))
        x = 0.0 if (zero_first and i == 0) else 10.0 + i
        rows.append(f"{ms0 + 400 * i},{t0 + 0.4 * i:.2f},{x:.2f},{x:.2f},{z:.2f},{flag}\n")
    return rows


def test_spotter_reader_rules_on_a_small_file(tmp_path: Path) -> None:
    t0 = 1.7e9
    rows = _spot_rows(t0, 10, 1000, "I", zero_first=True)  # power-up init: start-up
    rows += _spot_rows(t0 + 4.0, 50, 5000, amp=30.0)  # on deck: start-up
    rows += _spot_rows(t0 + 30.0, 5, 40000, "I", zero_first=True)  # restart: start-up
    rows += _spot_rows(t0 + 32.0, 6000, 42000)  # at sea: data
    rows.insert(200, "garbage line\n")  # odd rows
    rows.insert(300, "1,2\n")
    rows.insert(400, _SPOT_HDR)  # a repeated header
    dup = rows[500]
    rows.insert(501, dup)  # duplicated time stamp
    late = 5500  # a later restart, after the 1800 s start-up window: NaN, kept as a gap
    t_late = rows[late].split(",")[1]
    rows[late] = f"999,{t_late},0.00,0.00,0.00,I\n"
    path = tmp_path / "0001_FLT.csv"
    path.write_text(_SPOT_HDR + "".join(rows))
    rec = read_record(path)
    notes = " ".join(rec.notes)
    assert "65 start-up row(s) dropped" in notes, rec.notes  # 10 + 50 + 5
    assert "3 odd row(s) dropped" in notes
    assert "1 row(s) with duplicated or non-increasing GPS time dropped" in notes
    assert "1 later filter-initialisation row(s) set to NaN" in notes
    assert rec.t[0] == pytest.approx(t0 + 32.0)
    assert len(rec) == 6000 and rec.dt == 0.4
    assert rec.n_missing == 1 and rec.gaps == 1
    assert np.nanmax(np.abs(rec.z)) == pytest.approx(0.3, rel=0.01)  # mm -> m
    assert np.all(np.diff(rec.t) > 0)


def test_spotter_time_jump_is_a_gap_and_errors(tmp_path: Path) -> None:
    t0 = 1.7e9
    rows = _spot_rows(t0, 500, 0) + _spot_rows(t0 + 0.4 * 500 + 3.0, 500, 300000)
    path = tmp_path / "jump_FLT.csv"
    path.write_text(_SPOT_HDR + "".join(rows))
    rec = read_spotter_csv(path)
    assert len(rec) == 1000 and rec.gaps == 1 and rec.n_missing == 0  # nothing resampled
    assert rec.segments() == [(0, 500), (500, 1000)]
    assert "1 time jump(s)" in " ".join(rec.notes)
    nogps = tmp_path / "nogps_FLT.csv"
    nogps.write_text(_SPOT_HDR + "".join(_spot_rows(0.0, 50, 0)))
    with pytest.raises(HeavecompInputError, match="valid GPS"):
        read_record(nogps)
    onlyinit = tmp_path / "init_FLT.csv"
    onlyinit.write_text(_SPOT_HDR + "".join(_spot_rows(t0, 30, 0, "I")))
    with pytest.raises(HeavecompInputError, match="no usable data"):
        read_record(onlyinit)
    nocol = tmp_path / "nocol.csv"
    nocol.write_text("millis,outz(mm)\n1,2\n")
    with pytest.raises(HeavecompInputError, match="GPS_Epoch_Time"):
        read_record(nocol)


# --- generic CSV ----------------------------------------------------------
def _csv(path: Path, t: np.ndarray, z: list[str] | np.ndarray, header: str = "time,heave"):
    lines = [header] + [f"{float(a)!r},{b}" for a, b in zip(t, z, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("rate", [0.5, 1.28, 2.5, 20.0, 200.0])
def test_generic_csv_any_rate(tmp_path: Path, rate: float) -> None:
    t = 100.0 + np.arange(300) / rate
    path = _csv(tmp_path / "r.csv", t, np.round(np.sin(t), 6))
    rec = read_record(path)
    assert rec.dt == pytest.approx(1 / rate, rel=1e-9)
    assert rec.gaps == 0 and rec.n_missing == 0 and len(rec) == 300
    assert rec.segments() == [(0, 300)]
    assert "generic CSV" in rec.notes[0]


def test_generic_csv_nan_cells_are_counted_gaps(tmp_path: Path) -> None:
    t = np.arange(100) * 0.1
    z = [f"{v:.4f}" for v in np.sin(t)]
    z[10] = ""  # empty cell
    z[11] = "nan"  # same gap
    z[40] = "NaN"
    t[70:] += 1.0  # a time jump: third gap
    path = _csv(tmp_path / "g.csv", t, z)
    rec = read_record(path)
    assert rec.n_missing == 3 and rec.gaps == 3
    assert rec.segments() == [(0, 10), (12, 40), (41, 70), (70, 100)]
    assert rec.segments(2.9) == [(41, 70), (70, 100)]
    notes = " ".join(rec.notes)
    assert "3 empty/NaN heave cell(s)" in notes and "3 gap(s)" in notes
    # the strict reader still refuses them
    with pytest.raises(HeavecompInputError, match="not a number|NaN"):
        read_heave_csv(path)


def test_generic_csv_custom_columns_and_no_time_rows(tmp_path: Path) -> None:
    path = tmp_path / "c.csv"
    path.write_text("a,secs,z_m\n1,0.0,0.1\n2,0.5,0.2\n3,,0.3\n4,1.5,0.4\n5,2.0,0.5\n\n")
    rec = read_record(path, time_column="secs", heave_column="z_m")
    assert len(rec) == 4 and rec.dt == 0.5
    assert rec.gaps == 1  # 0.5 -> 1.5 s is a jump once the row without time is gone
    assert any("1 row(s) without a time dropped" in n for n in rec.notes)


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ("", "empty file"),
        ("time,heave\n", "only 0 data rows"),
        ("time,z\n0,1\n1,2\n2,3\n3,4\n", "no column 'heave'"),
        ("time,heave\n0,nan\n1,\n2,nan\n3,nan\n", "no usable data"),
        ("time,heave\n0,1\n1,abc\n2,3\n3,4\n", "line 3"),
        ("time,heave\n0,1\n1,2\n0.5,3\n3,4\n", "does not increase"),
        ("time,heave\n0,1\n1,2\n1,3\n3,4\n", "does not increase"),
    ],
)
def test_generic_csv_bad_files(tmp_path: Path, content: str, needle: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(content)
    with pytest.raises(HeavecompInputError, match=needle) as exc:
        read_record(path)
    assert "\n" not in str(exc.value)


def test_missing_file_and_directory(tmp_path: Path) -> None:
    for p in (tmp_path / "none.csv", tmp_path):
        with pytest.raises(HeavecompInputError, match="not found"):
            read_record(p)


# --- HeaveRecord ----------------------------------------------------------
def test_heave_record_gaps_and_segments() -> None:
    t = np.array([0, 1, 2, 3, 4, 5, 9, 10, 11, 12], dtype=float)
    z = np.array([np.nan, 1, 2, np.nan, np.nan, 5, 6, 7, np.nan, 9])
    rec = HeaveRecord(t, z, 1.0, "hand-made")
    # leading NaN, NaN run 3-4, jump 5 -> 9, NaN at 11: four gaps
    assert rec.gaps == 4
    assert rec.segments() == [(1, 3), (5, 6), (6, 8), (9, 10)]
    assert rec.segments(2.0) == [(1, 3), (6, 8)]
    # a jump next to NaN samples is one gap, not two
    rec2 = HeaveRecord([0, 1, 2, 6, 7], [1, 2, np.nan, 4, 5], 1.0)
    assert rec2.gaps == 1 and rec2.segments() == [(0, 2), (3, 5)]
    assert not rec.t.flags.writeable and not rec.z.flags.writeable
    with pytest.raises(HeavecompInputError, match="strictly increasing"):
        HeaveRecord([0, 1, 1], [0, 0, 0], 1.0)
    with pytest.raises(HeavecompInputError, match="dt"):
        HeaveRecord([0, 1, 2], [0, 0, 0], 0.0)
    inf = HeaveRecord([0, 1, 2], [0, np.inf, 0], 1.0)
    assert inf.n_missing == 1


# --- issue 17: CSV hygiene, the memory budget, the screen on the real records ----
def test_a_csv_with_a_byte_order_mark_is_read(tmp_path: Path) -> None:
    t = np.arange(50) * 0.1
    plain = _csv(tmp_path / "plain.csv", t, np.round(np.sin(t), 6))
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    a, b = read_record(plain), read_record(bom)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.z, b.z)
    assert read_heave_csv(bom)[1].size == 50


@pytest.mark.parametrize("head", ["time,\x1b[31mheave\x07", "time,\x1b]0;title\x07z,\x9b2J"])
def test_header_control_bytes_are_never_echoed(tmp_path: Path, head: str) -> None:
    path = tmp_path / "esc.csv"
    path.write_text(head + "\n0,1\n1,2\n2,3\n3,4\n", encoding="utf-8")
    with pytest.raises(HeavecompInputError, match="no column 'heave'") as exc:
        read_record(path)
    msg = str(exc.value)
    assert msg.isprintable() and "\\x1b" in msg and "\x1b" not in msg


def test_a_csv_too_big_for_memory_is_refused_before_it_is_read(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import csv

    t = np.arange(20000) * 0.1
    path = _csv(tmp_path / "big.csv", t, np.round(np.sin(t), 4))  # 20 000 rows, ~0.4 MB
    monkeypatch.setattr("heavecomp._budget.available_memory", lambda: 2 << 20)  # 2 MiB
    def never(*args: object, **kw: object) -> None:
        raise AssertionError("the file was read")
    monkeypatch.setattr(csv, "reader", never)
    with pytest.raises(HeavecompInputError, match=r"big.csv: needs about 3.\d+ MiB of memory"
                       r" \(a .* CSV of about 2\d,\d{3} rows, 200 B each\), 2 MiB available"):
        read_record(path)
    monkeypatch.undo()
    assert len(read_record(path)) == 20000  # with the machine's memory: read


def test_a_netcdf_too_big_for_memory_is_refused_before_z_is_read(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    n = 4000
    path = tmp_path / "x.nc"
    _write_cdip(path, 0.5 * np.sin(np.arange(n) * 0.3), np.ones(n))
    monkeypatch.setattr("heavecomp._budget.available_memory", lambda: 100_000)
    with pytest.raises(HeavecompInputError, match="x.nc: XYZ/z: needs about 781 KiB"):
        read_record(path)


def test_infinite_heave_cells_are_counted_apart_from_nan(tmp_path: Path) -> None:
    t = np.arange(40) * 0.1
    z = [f"{v:.4f}" for v in np.sin(t)]
    z[5], z[20], z[30] = "inf", "-inf", "nan"
    rec = read_record(_csv(tmp_path / "i.csv", t, z))
    assert rec.n_infinite == 2 and rec.n_missing == 3
    notes = " ".join(rec.notes)
    assert "1 empty/NaN heave cell(s)" in notes and "2 infinite heave cell(s)" in notes


@needs_cdip
def test_the_cdip_record_is_warned_of_its_rate_and_otherwise_unchanged(
        cdip: HeaveRecord) -> None:
    from heavecomp.simulation.measured import screen_record

    out = screen_record(cdip)
    # 1.28 Hz: the only warning, which says how little of the spectrum is near 0.64 Hz
    (line,) = out.warnings
    assert "sampled at 1.28 Hz, below 2 Hz" in line and "Nyquist frequency 0.64 Hz" in line
    share = float(line.split("0.64 Hz is ")[1].split(" %")[0])
    assert share < 1.0 and "little wave motion is lost" in line
    np.testing.assert_array_equal(out.record.z, cdip.z)  # the gate refused nothing
    assert out.record.segments() == cdip.segments()
    assert "0 implausible sample(s)" in out.record.notes[-1]


@needs_spotter
def test_the_spotter_record_passes_the_screen_without_a_warning(spotter: HeaveRecord) -> None:
    from heavecomp.simulation.measured import screen_record

    out = screen_record(spotter)
    assert out.warnings == ()
    np.testing.assert_array_equal(out.record.z, spotter.z)
