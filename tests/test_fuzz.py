"""Hypothesis fuzzing of the file readers and the datagram decoders (issue 11).

Property, for every reader: arbitrary input gives either a valid result (finite numbers
where numbers are returned; a heave record's missing samples are NaN) or
:class:`heavecomp._validation.HeavecompInputError`, never any other exception. The
datagram decoders never raise: they return a sample or :class:`Malformed`.

Sized to run in well under 40 s on 2 cores (``max_examples`` per test below).
"""

from __future__ import annotations

import json
import math
import struct
import tempfile
import zlib
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from heavecomp._validation import HeavecompInputError
from heavecomp.io import HeaveRecord, read_record, read_spotter_csv
from heavecomp.live import protocol
from heavecomp.operability.scatter import ScatterDiagram, read_scatter_csv
from heavecomp.rig import Rig, load_rig

FAST = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SLOW = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _file(name: str, content: bytes | str) -> Path:
    """``content`` in a fresh temporary file ``name`` (hypothesis reuses no fixture)."""
    path = Path(tempfile.mkdtemp(prefix="heavecomp-fuzz-")) / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8", errors="surrogatepass")
    return path


def _check_record(rec: HeaveRecord) -> None:
    assert isinstance(rec, HeaveRecord)
    assert np.all(np.isfinite(rec.t)) and np.all(np.diff(rec.t) > 0)
    assert not np.any(np.isinf(rec.z))  # missing samples are NaN, never +-inf
    assert math.isfinite(rec.dt) and rec.dt > 0


def _read(path: Path, reader=read_record) -> None:
    try:
        rec = reader(path)
    except HeavecompInputError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    _check_record(rec)


# --- (a) CSV motion and Spotter readers ---------------------------------------
number = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**6, 10**12).map(str),
    st.sampled_from(["", "nan", "NA", "-", "inf", "-inf", "1e309", "0x10", "1_0", " 3 ", "I"]),
    st.text(max_size=6),
)


@FAST
@given(st.binary(max_size=600))
def test_csv_reader_arbitrary_bytes(data: bytes) -> None:
    _read(_file("m.csv", data))


@FAST
@given(st.lists(st.tuples(number, number), max_size=40))
def test_csv_reader_time_heave_rows(rows: list[tuple[str, str]]) -> None:
    text = "time,heave\n" + "".join(f"{a},{b}\n" for a, b in rows)
    _read(_file("m.csv", text))


@FAST
@given(st.lists(st.floats(-1e3, 1e3), min_size=0, max_size=60),
       st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=60))
def test_csv_reader_numeric_columns(t: list[float], z: list[float]) -> None:
    text = "time,heave\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(t, z, strict=False))
    _read(_file("m.csv", text))


SPOTTER_HEAD = "millis,GPS_Epoch_Time(s),outx(mm),outy(mm),outz(mm)\n"


@FAST
@given(st.binary(max_size=600))
def test_spotter_reader_arbitrary_bytes(data: bytes) -> None:
    _read(_file("s.csv", SPOTTER_HEAD.encode() + data))


@FAST
@given(st.lists(st.tuples(number, st.one_of(number, st.floats(1.7e9, 1.8e9).map(repr)),
                          number, number, number, st.sampled_from(["", "I", "x"])),
                max_size=40))
def test_spotter_reader_rows(rows: list[tuple[str, ...]]) -> None:
    text = SPOTTER_HEAD + "".join(",".join(r) + "\n" for r in rows)
    _read(_file("s.csv", text), read_spotter_csv)


@FAST
@given(st.lists(st.floats(1.7e9, 1.7e9 + 500.0), min_size=4, max_size=60),
       st.floats(-1e4, 1e4))
def test_spotter_reader_time_orders(t: list[float], z: float) -> None:
    text = SPOTTER_HEAD + "".join(f"{k},{a!r},1,1,{z + k!r},\n" for k, a in enumerate(t))
    _read(_file("s.csv", text), read_spotter_csv)


# --- (b) rig TOML --------------------------------------------------------------
@SLOW
@given(st.text(alphabet=st.sampled_from(list("[]=.\"'#\n abcdefgwinchloopmru0123456789-+e"
                                              "_nainf,{}")), max_size=200))
def test_rig_loader_tomlish_text(text: str) -> None:
    path = _file("r.toml", text)
    try:
        rig = load_rig(path)
    except HeavecompInputError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    assert isinstance(rig, Rig)


def _toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return json.dumps(v)


def _known() -> dict[str, list[str]]:
    from dataclasses import fields

    from heavecomp.rig import _SECTION_TYPES

    return {sec: [f.name for f in fields(cls)] for sec, cls in _SECTION_TYPES.items()}


KNOWN = _known()
toml_scalar = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                        st.integers(-10**20, 10**20), st.booleans(),
                        st.text(max_size=8).filter(lambda s: "\x7f" not in s))
toml_value = st.one_of(toml_scalar, st.lists(toml_scalar, max_size=4))


@st.composite
def rig_documents(draw: st.DrawFn) -> dict[str, dict[str, object]]:
    secs = draw(st.lists(st.one_of(st.sampled_from(sorted(KNOWN)),
                                   st.from_regex(r"[a-z]{1,6}", fullmatch=True)),
                         max_size=4, unique=True))
    doc = {}
    for sec in secs:
        keys = draw(st.lists(st.one_of(st.sampled_from(KNOWN.get(sec, ["x"])),
                                       st.from_regex(r"[a-z_]{1,8}", fullmatch=True)),
                             max_size=4, unique=True))
        doc[sec] = {k: draw(toml_value) for k in keys}
    return doc


@SLOW
@given(rig_documents())
def test_rig_loader_valid_toml_random_values(doc: dict[str, dict[str, object]]) -> None:
    text = "".join(f"[{sec}]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in tab.items())
                   for sec, tab in doc.items())
    path = _file("r.toml", text)
    try:
        rig = load_rig(path)
    except HeavecompInputError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    assert isinstance(rig, Rig)
    for sec in ("winch", "mru", "loop"):
        for v in vars(getattr(rig, sec)).values():
            if isinstance(v, float):
                assert math.isfinite(v)


# --- (c) live datagram decoders ------------------------------------------------
def _finite_sample(out: object) -> None:
    if isinstance(out, protocol.Malformed):
        assert out.reason
        return
    for name in ("timestamp", "heave", "roll", "pitch", "y", "v", "u", "heave_accel",
                 "sway_accel"):
        v = getattr(out, name, None)
        if isinstance(v, float):
            assert math.isfinite(v), (name, v)


@FAST
@given(st.binary(max_size=64))
def test_decoders_arbitrary_bytes(data: bytes) -> None:
    for decode in (protocol.decode_mru, protocol.decode_winch, protocol.decode_command,
                   protocol.decode_tss1):
        _finite_sample(decode(data))
    _finite_sample(protocol.decode_mru_datagram(data, "heavecomp"))
    _finite_sample(protocol.decode_mru_datagram(data, "tss1"))


any_double = st.floats(allow_nan=True, allow_infinity=True, width=64)
u32 = st.integers(0, 0xFFFFFFFF)


@FAST
@given(st.sampled_from(list(protocol.Kind)), st.integers(0, 255), st.integers(0, 255), u32,
       any_double, st.lists(any_double, min_size=3, max_size=3), u32, u32, st.booleans())
def test_decoders_valid_crc(kind: protocol.Kind, version: int, kind_byte: int, seq: int,
                            stamp: float, doubles: list[float], word: int, flags: int,
                            right_header: bool) -> None:
    """Frames with a valid CRC (right or wrong magic, version, kind) and any field values."""
    head = struct.pack("<2sBBId", protocol.MAGIC if right_header else b"XY",
                       protocol.VERSION if right_header else version,
                       int(kind) if right_header else kind_byte, seq, stamp)
    body = {protocol.Kind.MRU: struct.pack("<dddI", *doubles, flags),
            protocol.Kind.WINCH: struct.pack("<ddI", *doubles[:2], flags),
            protocol.Kind.COMMAND: struct.pack("<dII", doubles[0], word, flags)}[kind]
    data = head + body
    data += struct.pack("<I", zlib.crc32(data))
    for decode in (protocol.decode_mru, protocol.decode_winch, protocol.decode_command):
        out = decode(data)
        _finite_sample(out)
    if right_header and all(math.isfinite(v) for v in (stamp, *doubles)):
        decoded = {protocol.Kind.MRU: protocol.decode_mru, protocol.Kind.WINCH:
                   protocol.decode_winch, protocol.Kind.COMMAND: protocol.decode_command}[kind]
        assert not isinstance(decoded(data), protocol.Malformed)


@FAST
@given(st.from_regex(rb":[0-9A-Fa-f]{2}[0-9A-Fa-f]{4} [ +-]\d{4}[A-Za-z][ +-]\d{4} [ +-]\d{4}"
                     rb"(\r\n|\n)?", fullmatch=True),
       st.text(alphabet="UGHFuhfx", max_size=4))
def test_tss1_sentences(data: bytes, ok: str) -> None:
    out = protocol.decode_tss1(data, ok or "F")
    _finite_sample(out)
    if len(data) <= protocol.TSS1_LENGTH:
        assert not isinstance(out, protocol.Malformed)
        assert abs(out.heave) <= 99.99 + 1e-9


# --- (d) scatter CSV -------------------------------------------------------------
cell = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                 st.integers(-5, 10**6).map(str), st.sampled_from(["", "x", "1e309", "-0"]))


@FAST
@given(st.binary(max_size=400))
def test_scatter_reader_arbitrary_bytes(data: bytes) -> None:
    _scatter(_file("s.csv", data))


@FAST
@given(st.sampled_from(["Hs/Tp count", "Hs/Tz probability", "Hs/Tp", "hs,tp,count"]),
       st.lists(cell, min_size=1, max_size=5),
       st.lists(st.lists(cell, min_size=1, max_size=6), min_size=0, max_size=6))
def test_scatter_reader_tables(corner: str, head: list[str], rows: list[list[str]]) -> None:
    text = corner + ("," + ",".join(head) if "," not in corner else "") + "\n"
    text += "".join(",".join(r) + "\n" for r in rows)
    _scatter(_file("s.csv", text))


def _scatter(path: Path) -> None:
    try:
        d = read_scatter_csv(path)
    except HeavecompInputError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    assert isinstance(d, ScatterDiagram)
    p = np.asarray(d.probability)
    assert np.all(np.isfinite(p)) and np.all(p >= 0) and abs(float(p.sum()) - 1.0) < 1e-6
    assert np.all(np.isfinite(d.hs)) and np.all(np.isfinite(d.period))
    assume(True)
