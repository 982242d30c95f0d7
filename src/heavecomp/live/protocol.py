"""Datagram formats of the live loop: MRU samples, winch feedback, winch commands.

Two MRU formats are understood:

- **heavecomp** (binary, little-endian, 48 bytes): sequence number, timestamp,
  heave, roll, pitch and a status word, protected by a CRC-32;
- **TSS1** (ASCII, 27 bytes): the fixed-length heave/roll/pitch sentence that
  many motion reference units emit, ``:XXAAAA MHHHHQMRRRR MPPPP<CR><LF>``.

The winch side sends **winch feedback** (compensation displacement and speed)
and receives **commands** (spool command and status flags), both in the binary
heavecomp framing. Byte layouts and units are in ``docs/live.md``.

Units are SI throughout: seconds, metres, radians, m/s, m/s^2; the TSS1
centimetres and hundredths of a degree are converted here, once.

Attitude convention (the MRU industry's, used by TSS1): roll positive with the
port side up, pitch positive with the bow up. Note that
:mod:`heavecomp.vessel`'s body-frame pitch is positive bow *down*; the
simulator flips its sign when it fills a datagram.

Every decoder takes arbitrary bytes and never raises: it returns the decoded
message or a :class:`Malformed` with the reason, which the caller counts.

TSS1 sources (fields, scaling, status codes): NovAtel OEM7 SPAN log
documentation, "TSS1 Protocol for Heave, Roll and Pitch" (docs.novatel.com,
log 1456); Norwegian Subsea MRU API documentation, "TSS1"; University of Hawaii
UHDAS documentation, "MAHRS diagnostics: TSS1 message / interpreting the status
flag"; Kongsberg/Simrad EK80 interface help, "Teledyne TSS1 datagram format".
"""

from __future__ import annotations

import math
import re
import struct
import zlib
from dataclasses import dataclass
from enum import IntEnum, IntFlag

__all__ = [
    "MAGIC",
    "VERSION",
    "NO_SEQ",
    "MRU_FORMATS",
    "Kind",
    "MRUFlag",
    "WinchFlag",
    "CommandFlag",
    "MRUSample",
    "WinchFeedback",
    "Command",
    "Malformed",
    "encode_mru",
    "decode_mru",
    "encode_winch",
    "decode_winch",
    "encode_command",
    "decode_command",
    "encode_tss1",
    "decode_tss1",
    "decode_mru_datagram",
    "TSS1_OK_STATUS",
    "TSS1_STATUS",
    "TSS1_LENGTH",
]

MAGIC = b"HC"
VERSION = 1
NO_SEQ = 0xFFFFFFFF  # "no sequence number" in a command's mru_seq field
MRU_FORMATS = ("heavecomp", "tss1")

# header: magic, version, kind, sequence number [-], timestamp [s]
_HEADER = struct.Struct("<2sBBId")
_MRU_BODY = struct.Struct("<dddI")  # heave [m], roll [rad], pitch [rad], flags
_WINCH_BODY = struct.Struct("<ddI")  # y [m], v [m/s], flags
_COMMAND_BODY = struct.Struct("<dII")  # spool command [-], mru_seq, flags
_CRC = struct.Struct("<I")
MAX_DATAGRAM = 2048  # [bytes] receive buffer; every valid datagram is far shorter


class Kind(IntEnum):
    """Message kind in the heavecomp header."""

    MRU = 1
    WINCH = 2
    COMMAND = 3


class MRUFlag(IntFlag):
    """Status word of a heavecomp MRU datagram."""

    VALID = 1  # the MRU reports its data as settled and usable


class WinchFlag(IntFlag):
    """Status word of a winch feedback datagram."""

    VALID = 1  # encoders healthy
    WATCHDOG = 2  # the winch's own command watchdog is ramping it to a stop


class CommandFlag(IntFlag):
    """Status word of a command datagram: what the controller is doing."""

    TRAINING = 1  # collecting MRU data, winch held (u = u_hold)
    ENGAGED = 2  # compensating
    HOLD = 4  # inputs lost: last command held
    RAMP = 8  # inputs lost too long: ramping to u_hold
    SAFE = 16  # at the holding spool after a loss or a fault
    STOPPING = 32  # shutting down: ramping to u_hold
    FINAL = 64  # last command of the session (u = u_hold)
    FAULT = 128  # the controller failed (exception or non-finite output)


@dataclass(frozen=True)
class MRUSample:
    """One motion sample.

    Attributes
    ----------
    seq : int or None
        Sender's sequence number (heavecomp format); None for TSS1, which has none.
    timestamp : float or None
        Sender's clock at the measurement [s]; None for TSS1 (the sentence is valid
        when its first byte is sent, so the receiver stamps it on arrival).
    heave : float
        Vertical displacement at the measured point, positive up [m].
    roll : float
        Roll angle, positive port side up [rad].
    pitch : float
        Pitch angle, positive bow up [rad].
    valid : bool
        The MRU says the data are usable (heavecomp: :attr:`MRUFlag.VALID`; TSS1: a
        settled status code, see :data:`TSS1_OK_STATUS`).
    status : str
        TSS1 status character ("" for the heavecomp format).
    heave_accel : float or None
        TSS1 vertical (heave) acceleration, positive up [m/s^2].
    sway_accel : float or None
        TSS1 horizontal acceleration magnitude [m/s^2].
    """

    seq: int | None
    timestamp: float | None
    heave: float
    roll: float
    pitch: float
    valid: bool = True
    status: str = ""
    heave_accel: float | None = None
    sway_accel: float | None = None


@dataclass(frozen=True)
class WinchFeedback:
    """Winch encoders, sent by the winch to the controller.

    Attributes
    ----------
    seq : int
        Sequence number [-].
    timestamp : float
        Sender's clock [s].
    y : float
        Compensation displacement of the hook, positive paying out, i.e. the
        direction that follows the crane tip up [m].
    v : float
        Compensation speed dy/dt [m/s].
    flags : WinchFlag
        Status word.
    """

    seq: int
    timestamp: float
    y: float
    v: float
    flags: WinchFlag = WinchFlag.VALID


@dataclass(frozen=True)
class Command:
    """Spool command, sent by the controller to the winch.

    Attributes
    ----------
    seq : int
        Sequence number [-].
    timestamp : float
        Controller's clock when the command was computed [s].
    u : float
        Servo-valve spool command, a fraction of full opening [-], finite and within
        the controller's [u_min, u_max].
    mru_seq : int
        Sequence number of the MRU sample the command was computed from
        (:data:`NO_SEQ` if none or unknown); lets the winch side measure the loop
        latency.
    flags : CommandFlag
        What the controller is doing.
    """

    seq: int
    timestamp: float
    u: float
    mru_seq: int = NO_SEQ
    flags: CommandFlag = CommandFlag.TRAINING


@dataclass(frozen=True)
class Malformed:
    """A datagram that could not be used, and why (one short line)."""

    reason: str


# --- binary framing -------------------------------------------------------
def _frame(kind: Kind, seq: int, timestamp: float, body: bytes) -> bytes:
    head = _HEADER.pack(MAGIC, VERSION, int(kind), seq & 0xFFFFFFFF, float(timestamp))
    data = head + body
    return data + _CRC.pack(zlib.crc32(data))


def _unframe(data: bytes, kind: Kind, body: struct.Struct) -> tuple | Malformed:
    """Header fields + body fields of a heavecomp datagram, or why not."""
    size = _HEADER.size + body.size + _CRC.size
    if len(data) != size:
        return Malformed(f"length {len(data)} bytes, expected {size}")
    (crc,) = _CRC.unpack_from(data, size - _CRC.size)
    if zlib.crc32(data[: size - _CRC.size]) != crc:
        return Malformed("CRC mismatch")
    magic, version, got_kind, seq, stamp = _HEADER.unpack_from(data, 0)
    if magic != MAGIC:
        return Malformed(f"bad magic {magic!r}")
    if version != VERSION:
        return Malformed(f"unsupported version {version}")
    if got_kind != kind:
        return Malformed(f"message kind {got_kind}, expected {int(kind)} ({kind.name})")
    fields = body.unpack_from(data, _HEADER.size)
    if not all(math.isfinite(v) for v in (stamp, *fields) if isinstance(v, float)):
        return Malformed("non-finite value")
    return (seq, stamp, *fields)


def _require_finite(**values: float) -> None:
    for name, v in values.items():
        if not math.isfinite(v):
            raise ValueError(f"{name} must be finite to be sent, got {v!r}")


def encode_mru(sample: MRUSample) -> bytes:
    """The heavecomp binary datagram of ``sample`` (its seq and timestamp are required).

    Raises ValueError on a non-finite value: a sender bug, never sent.
    """
    if sample.seq is None or sample.timestamp is None:
        raise ValueError("a heavecomp MRU datagram needs a sequence number and a timestamp")
    _require_finite(heave=sample.heave, roll=sample.roll, pitch=sample.pitch,
                    timestamp=sample.timestamp)
    flags = MRUFlag.VALID if sample.valid else MRUFlag(0)
    body = _MRU_BODY.pack(sample.heave, sample.roll, sample.pitch, int(flags))
    return _frame(Kind.MRU, sample.seq, sample.timestamp, body)


def decode_mru(data: bytes) -> MRUSample | Malformed:
    """Decode a heavecomp MRU datagram; never raises."""
    out = _unframe(data, Kind.MRU, _MRU_BODY)
    if isinstance(out, Malformed):
        return out
    seq, stamp, heave, roll, pitch, flags = out
    return MRUSample(seq, stamp, heave, roll, pitch, valid=bool(flags & MRUFlag.VALID))


def encode_winch(fb: WinchFeedback) -> bytes:
    """The winch feedback datagram of ``fb`` (ValueError on a non-finite value)."""
    _require_finite(y=fb.y, v=fb.v, timestamp=fb.timestamp)
    body = _WINCH_BODY.pack(fb.y, fb.v, int(fb.flags))
    return _frame(Kind.WINCH, fb.seq, fb.timestamp, body)


def decode_winch(data: bytes) -> WinchFeedback | Malformed:
    """Decode a winch feedback datagram; never raises."""
    out = _unframe(data, Kind.WINCH, _WINCH_BODY)
    if isinstance(out, Malformed):
        return out
    seq, stamp, y, v, flags = out
    return WinchFeedback(seq, stamp, y, v, WinchFlag(flags & 0x3))


def encode_command(cmd: Command) -> bytes:
    """The command datagram of ``cmd`` (ValueError on a non-finite command)."""
    _require_finite(u=cmd.u, timestamp=cmd.timestamp)
    body = _COMMAND_BODY.pack(cmd.u, cmd.mru_seq & 0xFFFFFFFF, int(cmd.flags))
    return _frame(Kind.COMMAND, cmd.seq, cmd.timestamp, body)


def decode_command(data: bytes) -> Command | Malformed:
    """Decode a command datagram; never raises."""
    out = _unframe(data, Kind.COMMAND, _COMMAND_BODY)
    if isinstance(out, Malformed):
        return out
    seq, stamp, u, mru_seq, flags = out
    return Command(seq, stamp, u, mru_seq, CommandFlag(flags & 0xFF))


# --- TSS1 -----------------------------------------------------------------
TSS1_LENGTH = 27  # [bytes] including <CR><LF>
TSS1_SWAY_LSB = 0.03835  # [m/s^2] horizontal acceleration, one unsigned byte
TSS1_HEAVE_ACCEL_LSB = 0.000625  # [m/s^2] vertical acceleration, 16-bit two's complement
TSS1_HEAVE_LSB = 0.01  # [m] heave, 4 decimal digits and a sign
TSS1_ANGLE_LSB = math.radians(0.01)  # [rad] roll and pitch, 4 decimal digits and a sign

#: TSS1 status codes (upper case: settled; lower case: still settling).
TSS1_STATUS = {
    "U": "unaided, settled", "u": "unaided, settling",
    "G": "GPS/speed aided, settled", "g": "GPS/speed aided, settling",
    "H": "heading aided, settled", "h": "heading aided, settling",
    "F": "fully aided, settled", "f": "fully aided, settling",
}
#: Status codes whose data are used. NovAtel SPAN receivers use "F" (INS active) and
#: "H" (INS not aligned) instead: give ``ok_status="F"`` for those.
TSS1_OK_STATUS = frozenset("UGHF")

_TSS1 = re.compile(
    rb":([0-9A-Fa-f]{2})([0-9A-Fa-f]{4}) ([ +-])(\d{4})([A-Za-z])([ +-])(\d{4}) ([ +-])(\d{4})"
)


def _sign(c: bytes) -> float:
    return -1.0 if c == b"-" else 1.0


def decode_tss1(
    data: bytes, ok_status: frozenset[str] | str = TSS1_OK_STATUS
) -> MRUSample | Malformed:
    """Parse one TSS1 sentence ``:XXAAAA MHHHHQMRRRR MPPPP<CR><LF>``; never raises.

    Fields: XX horizontal acceleration (hex, unsigned, 0.03835 m/s^2 per bit);
    AAAA vertical acceleration (hex, 16-bit two's complement, 0.000625 m/s^2 per
    bit, positive up); M a sign (space or "+" positive, "-" negative); HHHH heave
    [cm], positive up; Q the status code (:data:`TSS1_STATUS`); RRRR roll and PPPP
    pitch [0.01 deg], roll positive port up, pitch positive bow up.

    A sentence that parses but whose status is not in ``ok_status`` is returned
    with ``valid=False`` (unusable, not malformed). The trailing <CR><LF> may be
    missing or a bare <LF>; anything else around the sentence is malformed.
    """
    if len(data) > TSS1_LENGTH:
        return Malformed(f"length {len(data)} bytes, a TSS1 sentence has {TSS1_LENGTH}")
    body = data
    if body.endswith(b"\r\n"):
        body = body[:-2]
    elif body.endswith(b"\n"):
        body = body[:-1]
    m = _TSS1.fullmatch(body)
    if m is None:
        return Malformed("not a TSS1 sentence")
    xx, aaaa, s_h, hhhh, q, s_r, rrrr, s_p, pppp = m.groups()
    raw = int(aaaa, 16)
    accel = (raw - 0x10000 if raw >= 0x8000 else raw) * TSS1_HEAVE_ACCEL_LSB
    status = q.decode("ascii")
    ok = status in (frozenset(ok_status) if isinstance(ok_status, str) else ok_status)
    return MRUSample(
        seq=None,
        timestamp=None,
        heave=_sign(s_h) * int(hhhh) * TSS1_HEAVE_LSB,
        roll=_sign(s_r) * int(rrrr) * TSS1_ANGLE_LSB,
        pitch=_sign(s_p) * int(pppp) * TSS1_ANGLE_LSB,
        valid=ok,
        status=status,
        heave_accel=accel,
        sway_accel=int(xx, 16) * TSS1_SWAY_LSB,
    )


def _tss1_field(value: float, lsb: float) -> tuple[str, int]:
    """Sign character and 4-digit magnitude, saturated at 9999 LSB."""
    n = min(round(abs(value) / lsb), 9999)
    return ("-" if value < 0.0 and n > 0 else " "), n


def encode_tss1(
    heave: float,
    roll: float,
    pitch: float,
    status: str = "F",
    heave_accel: float = 0.0,
    sway_accel: float = 0.0,
) -> bytes:
    """A TSS1 sentence (27 bytes with <CR><LF>); values saturate at the format's range.

    Parameters
    ----------
    heave : float
        Heave, positive up [m] (range +-99.99 m, 1 cm resolution).
    roll, pitch : float
        Roll (port up +) and pitch (bow up +) [rad] (range +-99.99 deg, 0.01 deg).
    status : str
        One status character (:data:`TSS1_STATUS`).
    heave_accel : float
        Vertical acceleration, positive up [m/s^2] (range about +-20.48 m/s^2).
    sway_accel : float
        Horizontal acceleration magnitude [m/s^2] (0 .. 9.78 m/s^2).
    """
    _require_finite(heave=heave, roll=roll, pitch=pitch, heave_accel=heave_accel,
                    sway_accel=sway_accel)
    if len(status) != 1 or not status.isalpha() or not status.isascii():
        raise ValueError(f"status must be one ASCII letter, got {status!r}")
    xx = min(max(round(sway_accel / TSS1_SWAY_LSB), 0), 0xFF)
    aa = min(max(round(heave_accel / TSS1_HEAVE_ACCEL_LSB), -0x8000), 0x7FFF) & 0xFFFF
    sh, h = _tss1_field(heave, TSS1_HEAVE_LSB)
    sr, r = _tss1_field(roll, TSS1_ANGLE_LSB)
    sp, p = _tss1_field(pitch, TSS1_ANGLE_LSB)
    return f":{xx:02X}{aa:04X} {sh}{h:04d}{status}{sr}{r:04d} {sp}{p:04d}\r\n".encode("ascii")


def decode_mru_datagram(
    data: bytes, fmt: str, ok_status: frozenset[str] | str = TSS1_OK_STATUS
) -> MRUSample | Malformed:
    """Decode an MRU datagram in format ``fmt`` ("heavecomp" or "tss1"); never raises."""
    if fmt == "tss1":
        return decode_tss1(data, ok_status)
    return decode_mru(data)
