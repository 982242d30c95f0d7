"""Issue 11's bad-input table: every subcommand and every file reader refuses bad input cleanly.

Each case runs the command line in-process (:func:`heavecomp.cli.main`, the function the
``heavecomp`` console script calls) and asserts what a user sees:

* exit status 2;
* exactly one non-empty line on stderr, with no ``Traceback``;
* the line names what the user typed: the option (``--hours``), the key
  (``winch.n_motors``) or the file (``bad.csv``) and what is wrong in it;
* nothing written: the working folder (the default ``--out`` folders) and the ``--out``
  folder stay empty.

The validation must happen before any simulation: each case runs in well under a second.
:func:`test_case_count` prints the number of cases per subcommand and reader (run
``pytest tests/test_bad_inputs_table.py -q -s``).

Placeholders in the command lines: ``{in}`` is the folder of the case's input files,
``{out}`` the ``--out`` folder (inside the working folder).
"""

from __future__ import annotations

import collections
import signal
import struct
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from heavecomp.cli import main

# --- input files -------------------------------------------------------------

PNG = b"\x89PNG\r\n\x1a\n" + b"\0\0\0\rIHDR" + bytes(range(256)) * 4


def _csv(rows: int = 2000, dt: float = 0.1) -> str:
    t = np.arange(rows) * dt
    z = 0.5 * np.sin(2 * np.pi * t / 8.0)
    return "time,heave\n" + "".join(f"{a:.3f},{b:.5f}\n" for a, b in zip(t, z, strict=True))


def _csv_with(line: int, text: str) -> str:
    """The good CSV with data row ``line`` (1 = first data row) replaced by ``text``."""
    lines = _csv().splitlines()
    lines[line] = text
    return "\n".join(lines) + "\n"


SPOTTER_HEAD = "millis,GPS_Epoch_Time(s),outx(mm),outy(mm),outz(mm)\n"


def _spotter(rows: int = 400, backward_at: int | None = None) -> str:
    t = 1736538258.0 + 0.4 * np.arange(rows)
    if backward_at is not None:
        t[backward_at] = t[backward_at - 1] - 5.0
    z = 500 * np.sin(2 * np.pi * t / 6.0)
    body = "".join(f"{int(1000 * k)},{a:.2f},1.00,2.00,{b:.2f},\n"
                   for k, (a, b) in enumerate(zip(t, z, strict=True)))
    return SPOTTER_HEAD + body


def _cdip(path: Path, *, n: int = 400, units: str = "nanoseconds since 2022-01-02 00:00:00",
          z: object = None, rate: object = 1.28, t: object = None,
          z_group: bool = False, t_group: bool = False, z_units: str | None = None) -> None:
    import h5py

    with h5py.File(path, "w") as f:
        g = f.create_group("XYZ")
        if z_group:
            g.create_group("z").create_dataset("inner", data=np.zeros(3))
        else:
            g["z"] = (np.asarray(0.5 * np.sin(np.arange(n) * 0.3), dtype=np.float32)
                      if z is None else z)
            if z_units is not None:
                g["z"].attrs["units"] = np.bytes_(z_units.encode())
        g["FlagPrimary"] = np.ones(n, dtype=np.uint8)
        if t_group:
            g.create_group("t")
        else:
            g["t"] = (np.arange(n) * int(1e9 / 1.28)).astype(np.int64) if t is None else t
            g["t"].attrs["units"] = np.bytes_(units.encode())
        if rate is not None:
            g["SampleRate"] = rate


def _cdip_file(**kw: object) -> Callable[[Path], None]:
    return lambda path: _cdip(path, **kw)


def _rig(*edits: tuple[str, str]) -> Callable[[Path], None]:
    """The default rig file with ``key = value`` lines replaced (``(key, new line)``)."""
    def make(path: Path) -> None:
        from heavecomp.rig import Rig

        lines = Rig.default().to_toml().splitlines()
        for key, new in edits:
            if key.startswith("["):  # a new section or line at the end
                lines.append(new)
                continue
            sec, name = key.split(".")
            at = lines.index(f"[{sec}]")
            k = next(i for i in range(at, len(lines)) if lines[i].startswith(f"{name} ="))
            lines[k] = new
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return make


def _rao(mutate: Callable[[list[list[str]]], None] | None = None,
         header: str | None = None) -> Callable[[Path], None]:
    """The shipped RAO table (or a small grid) with ``mutate`` applied to its data rows."""
    def make(path: Path) -> None:
        cols = ("omega_rad_s,heading_deg,heave_re,heave_im,roll_re,roll_im,pitch_re,pitch_im"
                if header is None else header)
        rows = []
        for w in (0.2, 0.5, 1.0, 2.0):
            for h in (0.0, 90.0, 180.0):
                rows.append([f"{w}", f"{h}", "0.9", "0.0", "0.01", "0.0", "0.02", "0.0"])
        if mutate is not None:
            mutate(rows)
        path.write_text(cols + "\n" + "".join(",".join(r) + "\n" for r in rows),
                        encoding="utf-8")
    return make


def _set(row: int, col: int, text: str) -> Callable[[list[list[str]]], None]:
    def f(rows: list[list[str]]) -> None:
        rows[row][col] = text
    return f


SCATTER_HEAD = "Hs/Tp count,5,7,9\n"
SCATTER_OK = SCATTER_HEAD + "1,10,20,5\n2,5,30,10\n3,0,10,8\n"


def _criteria(line: str) -> str:
    return f"[criteria]\n{line}\n"


def _png_crc() -> bytes:  # a valid PNG chunk, so that the file really is one
    data = b"IHDR" + struct.pack(">IIBBBBB", 1, 1, 8, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + data
            + struct.pack(">I", zlib.crc32(data)))


# --- the table ---------------------------------------------------------------
# (group, id, argv, files: name -> text | bytes | callable(path), words the line must hold)
Files = dict[str, object]
CASES: list[tuple[str, str, list[str], Files, tuple[str, ...]]] = []


def case(group: str, cid: str, argv: str | list[str], *words: str,
         files: Files | None = None) -> None:
    CASES.append((group, cid, argv.split() if isinstance(argv, str) else argv,
                  files or {}, words))


SIM = "simulate --mode displacement"
# simulate: options
case("simulate", "hs-nan", f"{SIM} --hs nan", "--hs", "nan")
case("simulate", "hs-negative", f"{SIM} --hs -1", "--hs", "-1")
case("simulate", "hs-huge", f"{SIM} --hs 1e9", "--hs", "1e+09")
case("simulate", "hs-tiny", f"{SIM} --hs 1e-300", "--hs", "1e-300")
case("simulate", "hs-text", f"{SIM} --hs two", "--hs", "two")
case("simulate", "tp-tiny", f"{SIM} --hs 2 --tp 1e-6", "--tp", "1e-06")
case("simulate", "tp-huge", f"{SIM} --hs 2 --tp 1e6", "--tp", "1e+06")
case("simulate", "tp-inf", f"{SIM} --hs 2 --tp inf", "--tp", "inf")
case("simulate", "heading-inf", f"{SIM} --hs 2 --heading inf", "--heading")
case("simulate", "gamma-low", f"{SIM} --hs 2 --gamma 0.5", "--gamma", "0.5")
case("simulate", "gamma-huge", f"{SIM} --hs 2 --gamma 1e9", "--gamma")
case("simulate", "gamma-with-pm", f"{SIM} --hs 2 --gamma 2 --spectrum pm", "--gamma", "pm")
case("simulate", "spreading-zero", f"{SIM} --hs 2 --spreading 0", "--spreading")
case("simulate", "spreading-huge", f"{SIM} --hs 2 --spreading 1e9", "--spreading")
case("simulate", "delay-negative", f"{SIM} --hs 2 --delay -1", "--delay", "-1")
case("simulate", "delay-huge", f"{SIM} --hs 2 --delay 1e9", "--delay", "1e+09")
case("simulate", "delay-nan", f"{SIM} --hs 2 --delay nan", "--delay", "nan")
case("simulate", "mru-noise-negative", f"{SIM} --hs 2 --mru-noise -0.1", "--mru-noise")
case("simulate", "mru-noise-huge", f"{SIM} --hs 2 --mru-noise 1e9", "--mru-noise")
case("simulate", "mru-latency-big", f"{SIM} --hs 2 --mru-latency 5", "--mru-latency", "5")
case("simulate", "mru-model-unknown", f"{SIM} --hs 2 --mru-model gyro", "--mru-model", "gyro")
case("simulate", "mru-accuracy-unknown", f"{SIM} --hs 2 --mru-model inertial"
     " --mru-accuracy 1cm", "--mru-accuracy", "1cm")
case("simulate", "seed-negative", f"{SIM} --hs 2 --seed -1", "--seed", "-1")
case("simulate", "operator-speed-huge", f"{SIM} --hs 2 --operator-speed 1e9",
     "--operator-speed")
case("simulate", "operator-speed-nan", f"{SIM} --hs 2 --operator-speed nan",
     "--operator-speed")
case("simulate", "hours-zero", f"{SIM} --hs 2 --hours 0", "--hours", "0")
case("simulate", "hours-nan", f"{SIM} --hs 2 --hours nan", "--hours", "nan")
case("simulate", "hours-huge", f"{SIM} --hs 2 --hours 1e9", "--hours", "1e+09")
case("simulate", "controller-unknown", f"{SIM} --hs 2 --controller nope", "--controller",
     "nope")
case("simulate", "controller-escape", [*SIM.split(), "--hs", "2", "--controller",
                                       "\x1b[2Jx"], "--controller", "\\x1b")
case("simulate", "no-sea", SIM, "--hs", "--motion")
case("simulate", "mode-missing", "simulate --hs 2", "--mode")
case("simulate", "out-empty", [*SIM.split(), "--hs", "2", "--out", ""], "--out")
case("simulate", "out-is-file", f"{SIM} --hs 2 --out {{in}}/afile", "afile",
     files={"afile": "x"})
case("simulate", "motion-missing", f"{SIM} --motion {{in}}/nope.csv", "nope.csv")
case("simulate", "motion-and-hs", f"{SIM} --hs 2 --motion {{in}}/m.csv", "--motion", "--hs",
     files={"m.csv": _csv()})
case("simulate", "motion-scale-nan", f"{SIM} --motion {{in}}/m.csv --motion-scale nan",
     "--motion-scale", files={"m.csv": _csv()})
case("simulate", "motion-scale-zero", f"{SIM} --motion {{in}}/m.csv --motion-scale 0",
     "--motion-scale", files={"m.csv": _csv()})
case("simulate", "motion-column", f"{SIM} --motion {{in}}/m.csv --motion-column z",
     "m.csv", "'z'", "--motion-time-column/--motion-column", files={"m.csv": _csv()})
case("simulate", "motion-short", f"{SIM} --motion {{in}}/m.csv", "m.csv", "record",
     files={"m.csv": _csv(rows=400)})
case("simulate", "rig-missing", f"{SIM} --hs 2 --rig {{in}}/nope.toml", "nope.toml")

# predict: options
PRE = "predict --hs 2"
case("predict", "train-nan", f"{PRE} --train nan", "--train", "nan")
case("predict", "train-huge", f"{PRE} --train 1e9", "--train", "1e+09")
case("predict", "train-negative", f"{PRE} --train -5", "--train", "-5")
case("predict", "train-tiny", f"{PRE} --train 0.001", "--train", "0.4 s")
case("predict", "horizon-tiny", f"{PRE} --horizon 0.001", "--horizon", "0.1 s")
case("predict", "hs-tiny", "predict --hs 1e-300", "--hs", "1e-300")
case("predict", "input-train-tiny", "predict --input {in}/m.csv --train 0.2", "--train",
     "of --input", files={"m.csv": _csv()})
case("predict", "horizon-zero", f"{PRE} --horizon 0", "--horizon", "0")
case("predict", "horizon-huge", f"{PRE} --horizon 1e9", "--horizon", "1e+09")
case("predict", "horizon-inf", f"{PRE} --horizon inf", "--horizon", "inf")
case("predict", "seed-negative", f"{PRE} --seed -1", "--seed", "-1")
case("predict", "tp-tiny", f"{PRE} --tp 1e-6", "--tp", "1e-06")
case("predict", "tp-nan", f"{PRE} --tp nan", "--tp", "nan")
case("predict", "hs-huge", "predict --hs 50", "--hs", "50")
case("predict", "hs-nan", "predict --hs nan", "--hs", "nan")
case("predict", "no-sea", "predict", "--hs", "--input")
case("predict", "input-and-hs", f"{PRE} --input {{in}}/m.csv", "--input", "--hs",
     files={"m.csv": _csv()})
case("predict", "rolling-no-input", "predict --rolling", "--rolling", "--input")
case("predict", "predictor-unknown", "predict --rolling --input {in}/m.csv --predictor nope",
     "--predictor", "nope", files={"m.csv": _csv()})
case("predict", "refit-tiny", "predict --rolling --input {in}/m.csv --refit 1e-9",
     "--refit", "1e-09", files={"m.csv": _csv()})
case("predict", "refit-nan", "predict --rolling --input {in}/m.csv --refit nan",
     "--refit", "nan", files={"m.csv": _csv()})
case("predict", "rolling-horizon-tiny", "predict --rolling --input {in}/m.csv --horizon 1e-9",
     "--horizon", files={"m.csv": _csv(rows=6000)})
case("predict", "input-missing", "predict --input {in}/nope.csv", "nope.csv")
case("predict", "input-name-too-long", f"predict --input {{in}}/{'n' * 300}.csv", "--input",
     "304 bytes", "255")
case("predict", "input-path-too-long", "predict --input {in}/" + "d/" * 2100 + "m.csv",
     "--input", "PATH_MAX", "4095")
case("predict", "out-name-too-long", f"{PRE} --out {{out}}/{'n' * 300}", "--out", "255")
case("predict", "input-too-short", "predict --input {in}/m.csv --train 100 --horizon 15",
     "m.csv", "--train", files={"m.csv": _csv(rows=100)})
case("predict", "heave-column", "predict --input {in}/m.csv --heave-column z", "m.csv", "'z'",
     files={"m.csv": _csv()})
case("predict", "out-empty", ["predict", "--hs", "2", "--out", ""], "--out")
case("predict", "out-unwritable", f"{PRE} --out /proc/no/such", "/proc/no/such")

# reproduce and compare
case("reproduce", "seeds-zero", "reproduce --seeds 0", "--seeds", "0")
case("reproduce", "seeds-many", "reproduce --seeds 99", "--seeds", "99")
case("reproduce", "seeds-negative", "reproduce --seeds -3", "--seeds", "-3")
case("reproduce", "seeds-text", "reproduce --seeds many", "--seeds", "many")
case("reproduce", "out-empty", ["reproduce", "--out", ""], "--out")
case("reproduce", "out-unwritable", "reproduce --out /proc/no/such", "/proc/no/such")
case("reproduce", "rig-missing", "reproduce --rig {in}/nope.toml", "nope.toml")
case("compare", "seeds-zero", "compare --seeds 0", "--seeds", "0")
case("compare", "seeds-many", "compare --seeds 6", "--seeds", "6")
case("compare", "out-empty", ["compare", "--out", ""], "--out")
case("compare", "out-is-file", "compare --out {in}/afile", "afile", files={"afile": "x"})
case("compare", "rig-bad", "compare --rig {in}/r.toml", "r.toml", "winch.n_motors",
     files={"r.toml": _rig(("winch.n_motors", "n_motors = 0"))})

# bench, readme, init
case("bench", "out-unwritable", "bench --quick --out /proc/no/such", "/proc/no/such")
case("bench", "out-empty", ["bench", "--out", ""], "--out")
case("bench", "out-is-file", "bench --quick --out {in}/afile", "afile", files={"afile": "x"})
case("bench", "unknown-option", "bench --fast", "--fast")
case("readme", "file-missing", "readme --file {in}/nope.md", "nope.md")
case("readme", "file-binary", "readme --file {in}/README.md", "README.md",
     files={"README.md": PNG})
case("readme", "file-is-folder", "readme --file {in}", "--file")
case("readme", "results-missing", "readme --file {in}/R.md --results {in}/none", "none",
     files={"R.md": "# x\n"})
case("init", "exists", "init {in}/rig.toml", "rig.toml", "--force", files={"rig.toml": "x"})
case("init", "folder", "init {in}", "is a folder")
case("init", "unwritable", "init /proc/no/such/rig.toml", "/proc/no/such")
case("init", "no-file", "init", "file")
case("init", "name-too-long", f"init {{in}}/{'n' * 300}.toml", "init", "305 bytes", "255")

# live
LIVE = "live --simulate --duration 1"
case("live", "host-empty", ["live", "--simulate", "--host", ""], "--host")
case("live", "host-name", "live --simulate --host localhost", "--host", "localhost")
case("live", "delay-nan", f"{LIVE} --delay nan", "--delay", "nan")
case("live", "delay-huge", f"{LIVE} --delay 99", "--delay", "99")
case("live", "train-short", f"{LIVE} --train 0.1", "--train", "0.1")
case("live", "train-nan", f"{LIVE} --train nan", "--train", "nan")
case("live", "train-huge", f"{LIVE} --train 1e9", "--train", "1e+09")
case("live", "retrain-short", f"{LIVE} --retrain 0.1", "--retrain", "0.1")
case("live", "duration-negative", f"{LIVE} --duration -5", "--duration", "-5")
case("live", "duration-nan", "live --simulate --duration nan", "--duration", "nan")
case("live", "port-huge", f"{LIVE} --mru-port 70000", "--mru-port", "70000")
case("live", "ports-equal", f"{LIVE} --mru-port 6000 --winch-port 6000", "--winch-port")
case("live", "hs-without-simulate", "live --hs 2 --duration 1", "--simulate")
case("live", "drop-above-one", f"{LIVE} --drop 2", "--drop", "2")
case("live", "drop-nan", f"{LIVE} --drop nan", "--drop", "nan")
case("live", "outage-negative", f"{LIVE} --outage -1 5", "--outage")
case("live", "hold-time-nan", f"{LIVE} --hold-time nan", "--hold-time", "nan")
case("live", "ramp-time-negative", f"{LIVE} --ramp-time -1", "--ramp-time", "-1")
case("live", "controller-oracle", f"{LIVE} --controller oracle", "--controller", "oracle")
case("live", "sea-unknown", f"{LIVE} --sea S9", "--sea", "S9")
case("live", "seed-negative", f"{LIVE} --seed -1", "--seed", "-1")
case("live", "hs-nan", f"{LIVE} --hs nan", "--hs", "nan")
case("live", "tp-tiny", f"{LIVE} --hs 2 --tp 1e-6", "--tp", "1e-06")
case("live", "tss1-status-empty", [*LIVE.split(), "--format", "tss1", "--tss1-ok-status", ""],
     "--tss1-ok-status")
case("live", "motion-missing", f"{LIVE} --motion {{in}}/nope.csv", "nope.csv")
# issue 17: the MRU's timed faults of the simulator, checked as the winch's
case("live", "mru-fault-kind", f"{LIVE} --mru-fault wobble 1 1", "--mru-fault", "wobble")
case("live", "mru-fault-short", f"{LIVE} --mru-fault bias 1", "--mru-fault", "KIND START")
case("live", "mru-fault-nan", f"{LIVE} --mru-fault bias nan 1", "--mru-fault", "START", "nan")
case("live", "mru-fault-length", f"{LIVE} --mru-fault bias 1 0", "--mru-fault LENGTH", "0")
case("live", "mru-fault-size-dropout", f"{LIVE} --mru-fault dropout 1 1 3", "--mru-fault",
     "SIZE")
case("live", "mru-fault-size-huge", f"{LIVE} --mru-fault spike 1 1 1e9", "--mru-fault SIZE")
case("live", "winch-fault-size-inf", f"{LIVE} --winch-fault bias 1 1 inf", "--winch-fault",
     "SIZE", "inf")

# operability: options
OPS = "operability"
case("operability", "seeds-zero-time", f"{OPS} --method time --seeds 0", "--seeds", "0")
case("operability", "seeds-huge", f"{OPS} --method time --seeds 1000000000", "--seeds")
case("operability", "duration-short", f"{OPS} --duration 10", "--duration", "10")
case("operability", "duration-nan", f"{OPS} --duration nan", "--duration", "nan")
case("operability", "duration-huge", f"{OPS} --duration 1e9", "--duration")
case("operability", "headings-text", f"{OPS} --headings north", "--headings", "north")
case("operability", "headings-nan", f"{OPS} --headings 0,nan", "--headings", "nan")
case("operability", "headings-twice", f"{OPS} --headings 0,360", "--headings")
case("operability", "controllers-unknown", f"{OPS} --controllers pid,nope", "--controllers")
case("operability", "controllers-empty", f"{OPS} --controllers ,", "--controllers")
case("operability", "workers-zero", f"{OPS} --workers 0", "--workers", "0")
case("operability", "workers-and-scheduler", f"{OPS} --workers 2 --scheduler tcp://x:1",
     "--workers", "--scheduler")
case("operability", "out-empty", [OPS, "--out", ""], "--out")
case("operability", "rig-bad", f"{OPS} --rig {{in}}/r.toml", "r.toml", "loop.period",
     files={"r.toml": _rig(("loop.period", "period = 1e-9"))})

# file readers: generic CSV motion (predict --input, simulate --motion)
CSVIN = "predict --input {in}/m.csv"
case("csv", "empty", CSVIN, "m.csv", "empty", files={"m.csv": ""})
case("csv", "header-only", CSVIN, "m.csv", "rows", files={"m.csv": "time,heave\n"})
case("csv", "png", CSVIN, "m.csv", "PNG", files={"m.csv": _png_crc()})
case("csv", "binary-control", CSVIN, "m.csv", files={
    "m.csv": "time,heave\n" + "".join(f"{k},\x1b[31m\x07{k}\n" for k in range(10))})
case("csv", "time-backward", CSVIN, "m.csv", "line 52", "goes back",
     files={"m.csv": _csv_with(51, "0.1,0.3")})
case("csv", "time-repeated", CSVIN, "m.csv", "line 13", "repeats",
     files={"m.csv": _csv_with(12, "1.0,0.3")})
case("csv", "not-a-number", CSVIN, "m.csv", "line 6", "abc", files={
    "m.csv": _csv_with(5, "0.4,abc")})
case("csv", "time-inf", CSVIN, "m.csv", "line 4", files={"m.csv": _csv_with(3, "inf,0.1")})
case("csv", "heave-inf-all", CSVIN, "m.csv", "heave", files={
    "m.csv": "time,heave\n" + "".join(f"{k},inf\n" for k in range(10))})
case("csv", "heave-absurd", CSVIN, "m.csv", "line 8", files={"m.csv": _csv_with(7, "0.6,1e300")})
case("csv", "time-absurd", CSVIN, "m.csv", files={
    "m.csv": "time,heave\n" + "".join(f"{k}e300,0.1\n" for k in range(1, 10))})
case("csv", "latin1", CSVIN, "m.csv", files={"m.csv": "time,heave\n1,\xe9\n".encode("latin-1")})
case("csv", "folder", "predict --input {in}", "--input")
case("csv", "motion-backward", f"{SIM} --motion {{in}}/m.csv", "m.csv", "line 52",
     files={"m.csv": _csv_with(51, "0.1,0.3")})
case("csv", "nul-bytes", CSVIN, "m.csv", files={"m.csv": b"time,heave\n\0\0\0,\0\n" * 3})


def _rows(t: np.ndarray, z: np.ndarray, head: str = "time,heave") -> str:
    return head + "\n" + "".join(f"{a:.3f},{b:.5f}\n" for a, b in zip(t, z, strict=True))


def _sea(t: np.ndarray) -> np.ndarray:
    return 0.5 * np.sin(2 * np.pi * t / 8.0) + 0.3 * np.sin(2 * np.pi * t / 5.3 + 1.0)


def _sparse_csv(size: int) -> Callable[[Path], None]:
    """A CSV of ``size`` bytes: 64 KiB of rows, then a hole (no disk used)."""
    def write(path: Path) -> None:
        t = np.arange(5000) * 0.1
        path.write_text(_rows(t, _sea(t)))
        with path.open("r+b") as fh:
            fh.truncate(size)
    return write


_T_JUMP = np.r_[np.arange(0, 150, 0.1), np.arange(650, 800, 0.1)]  # 800 s, a 500 s jump
_T10 = np.arange(0, 300, 0.1)
case("csv", "time-jump-motion", f"{SIM} --motion {{in}}/m.csv", "--motion", "m.csv", "150 s",
     "time jump", files={"m.csv": _rows(_T_JUMP, _sea(_T_JUMP))})
case("csv", "time-jump-input", f"{CSVIN} --train 200", "--input", "m.csv", "no clean run",
     "150.0 s", files={"m.csv": _rows(_T_JUMP, _sea(_T_JUMP))})
case("csv", "flat-motion", f"{SIM} --motion {{in}}/m.csv", "--motion", "m.csv", "flat",
     "--motion-column", files={"m.csv": _rows(_T10, 0 * _T10)})
case("csv", "flat-input", CSVIN, "--input", "m.csv", "flat", "--heave-column",
     files={"m.csv": _rows(_T10, 0 * _T10)})
case("csv", "mm-motion", f"{SIM} --motion {{in}}/m.csv", "--motion", "m.csv", "implausible",
     "--motion-scale", files={"m.csv": _rows(_T10, 1000 * _sea(_T10))})
case("csv", "mm-input", CSVIN, "--input", "m.csv", "implausible", "metres",
     files={"m.csv": _rows(_T10, 1000 * _sea(_T10))})
case("csv", "spikes-input", CSVIN, "--input", "m.csv", "implausible", "5 %", files={
    "m.csv": _rows(_T10, np.where(np.arange(_T10.size) % 10 == 5, 500.0, _sea(_T10)))})
case("csv", "header-escape", CSVIN, "m.csv", "\\x1b", "--heave-column", files={
    "m.csv": _rows(_T10, _sea(_T10), head="time,\x1b[2J\x1b]0;x\x07heave")})
case("csv", "huge-file", CSVIN, "--input", "m.csv", "memory", "split",
     files={"m.csv": _sparse_csv(16 << 30)})
case("csv", "huge-file-motion", f"{SIM} --motion {{in}}/m.csv", "--motion", "m.csv",
     "memory", files={"m.csv": _sparse_csv(17 << 30)})

# issue 19.7: a record in another unit (every sample plausible to the gate, but the whole
# too large for a sea: a 20 s swell of 21 m amplitude), and a CSV hint naming simulate's own
# options
_T20 = np.arange(0, 400, 0.5)
_CM = _rows(_T20, 21.0 * np.sin(2 * np.pi * _T20 / 20.0))
case("csv", "range-motion", f"{SIM} --motion {{in}}/m.csv", "--motion", "m.csv", "range 42 m",
     "--motion-scale 0.001", files={"m.csv": _CM})
case("csv", "range-input", CSVIN, "--input", "m.csv", "std 14.85 m", "--motion-scale 0.001",
     files={"m.csv": _CM})
case("csv", "mm-input-scale-nan", f"{CSVIN} --motion-scale nan", "--motion-scale",
     files={"m.csv": _csv()})
case("csv", "semicolon-missing-column", CSVIN, "m.csv", "no column 'heave'", "'z'",
     files={"m.csv": "time;z\n" + "".join(f"{k},5;0,{k % 7}\n" for k in range(50))})

# CDIP netCDF
NC = "predict --input {in}/x.nc"
case("cdip", "bad-month", NC, "x.nc", "XYZ/t", files={
    "x.nc": _cdip_file(units="nanoseconds since 2022-13-02 00:00:00")})
case("cdip", "bad-unit", NC, "x.nc", "XYZ/t", files={
    "x.nc": _cdip_file(units="fortnights since 2022-01-02")})
case("cdip", "string-heave", NC, "x.nc", "XYZ/z", files={
    "x.nc": _cdip_file(z=np.array([b"up"] * 400))})
case("cdip", "empty-samplerate", NC, "x.nc", "XYZ/SampleRate", files={
    "x.nc": _cdip_file(rate=np.zeros(0, dtype=np.float32))})
case("cdip", "string-samplerate", NC, "x.nc", "XYZ/SampleRate", files={
    "x.nc": _cdip_file(rate=np.bytes_(b"fast"))})
case("cdip", "group-for-z", NC, "x.nc", "XYZ/z", files={"x.nc": _cdip_file(z_group=True)})
case("cdip", "group-for-t", NC, "x.nc", "XYZ/t", files={"x.nc": _cdip_file(t_group=True)})
case("cdip", "string-time", NC, "x.nc", "XYZ/t", files={
    "x.nc": _cdip_file(t=np.array([b"noon"] * 400))})
case("cdip", "time-backward", NC, "x.nc", "XYZ/t", "sample", files={
    "x.nc": _cdip_file(t=np.r_[np.arange(200), np.arange(100, 300)].astype(np.int64)
                       * 781250000)})
case("cdip", "time-nan", NC, "x.nc", "XYZ/t", files={
    "x.nc": _cdip_file(t=np.r_[np.arange(399.0), np.nan] * 0.78125,
                       units="seconds since 2022-01-02")})
case("cdip", "length-mismatch", NC, "x.nc", "length", files={
    "x.nc": _cdip_file(t=np.arange(10, dtype=np.int64))})
case("cdip", "z-units", NC, "x.nc", "units", files={"x.nc": _cdip_file(z_units="furlong")})
case("cdip", "z-absurd", NC, "x.nc", "XYZ/z", files={
    "x.nc": _cdip_file(z=np.full(400, 1e300))})
case("cdip", "flat", NC, "--input", "x.nc", "flat", files={
    "x.nc": _cdip_file(z=np.zeros(400, dtype=np.float32))})
case("cdip", "flat-motion", f"{SIM} --motion {{in}}/x.nc", "--motion", "x.nc", "flat",
     files={"x.nc": _cdip_file(z=np.full(400, 0.25, dtype=np.float32))})
case("cdip", "in-cm-as-m", NC, "--input", "x.nc", "implausible", files={
    "x.nc": _cdip_file(z=np.asarray(150 * np.sin(np.arange(400) * 0.3), dtype=np.float32))})
case("cdip", "text-as-nc", NC, "x.nc", "netCDF", files={"x.nc": "time,heave\n1,2\n"})
case("cdip", "empty-nc", NC, "x.nc", "netCDF", files={"x.nc": b""})
case("cdip", "truncated-hdf5", NC, "x.nc", "x.nc", files={
    "x.nc": b"\x89HDF\r\n\x1a\n" + b"\0" * 40})

# Sofar Spotter CSV
SPO = "predict --input {in}/s.csv"
case("spotter", "header-only", SPO, "s.csv", files={"s.csv": SPOTTER_HEAD})
case("spotter", "no-gps-column", SPO, "s.csv", "GPS_Epoch_Time", files={
    "s.csv": "millis,outx(mm),outy(mm),outz(mm)\n1,2,3,4\n"})
case("spotter", "no-gps-fix", SPO, "s.csv", "GPS", files={
    "s.csv": SPOTTER_HEAD + "".join(f"{k},{k},1,1,{k},\n" for k in range(50))})
case("spotter", "time-backward", SPO, "s.csv", "line 202", "goes back", files={
    "s.csv": _spotter(backward_at=200)})
case("spotter", "binary", SPO, "s.csv", files={
    "s.csv": SPOTTER_HEAD.encode() + bytes(range(256)) * 8})
case("spotter", "absurd-heave", SPO, "s.csv", "outz", files={
    "s.csv": _spotter().replace("\n", "\n0,1736538250.0,1.00,2.00,1e300,\n", 2)})
case("spotter", "flat", SPO, "--input", "s.csv", "flat", files={
    "s.csv": SPOTTER_HEAD + "".join(f"{k},{1736538258.0 + 0.4 * k:.2f},1.00,2.00,7.00,\n"
                                    for k in range(400))})
case("spotter", "header-escape", SPO, "s.csv", "\\x1b", "Spotter", files={
    "s.csv": "millis,\x1b[31mGPS_Epoch_Time(s),outx(mm),outy(mm),outz(mm)\n1,2,3,4,5\n"})

# rig TOML (simulate --rig / reproduce --rig / live --rig)
RIG = f"{SIM} --hs 2 --rig {{in}}/r.toml"
case("rig", "not-toml", RIG, "r.toml", "TOML", files={"r.toml": "this is = = not toml"})
case("rig", "png", RIG, "r.toml", files={"r.toml": PNG})
case("rig", "unknown-section", RIG, "r.toml", "[crane]", files={
    "r.toml": "[crane]\nx = 1\n"})
case("rig", "unknown-key", RIG, "r.toml", "winch.motors", files={
    "r.toml": "[winch]\nmotors = 8\n"})
case("rig", "n-motors-zero", RIG, "r.toml", "winch.n_motors", files={
    "r.toml": _rig(("winch.n_motors", "n_motors = 0"))})
case("rig", "n-motors-float", RIG, "r.toml", "winch.n_motors", files={
    "r.toml": _rig(("winch.n_motors", "n_motors = 1.5"))})
case("rig", "stroke-nan", RIG, "r.toml", "winch.stroke", files={
    "r.toml": _rig(("winch.stroke", "stroke = nan"))})
case("rig", "stroke-inf", RIG, "r.toml", "winch.stroke", files={
    "r.toml": _rig(("winch.stroke", "stroke = inf"))})
case("rig", "stroke-absurd", RIG, "r.toml", "winch.stroke", files={
    "r.toml": _rig(("winch.stroke", "stroke = 1e300"))})
case("rig", "load-text", RIG, "r.toml", "winch.load_mass", files={
    "r.toml": _rig(("winch.load_mass", 'load_mass = "heavy"'))})
case("rig", "dead-time-big", RIG, "r.toml", "loop.dead_time", files={
    "r.toml": _rig(("loop.dead_time", "dead_time = 50.0"))})
case("rig", "period-tiny", RIG, "r.toml", "loop.period", files={
    "r.toml": _rig(("loop.period", "period = 1e-9"))})
case("rig", "plant-step-tiny", RIG, "r.toml", "loop.plant_step", files={
    "r.toml": _rig(("loop.plant_step", "plant_step = 1e-12"))})
case("rig", "rate-mismatch", RIG, "r.toml", "mru.rate", files={
    "r.toml": _rig(("mru.rate", "rate = 50.0"))})
case("rig", "mru-model-unknown", RIG, "r.toml", "mru.model", "gyro", files={
    "r.toml": _rig(("mru.model", 'model = "gyro"'))})
case("rig", "mru-model-number", RIG, "r.toml", "mru.model", files={
    "r.toml": _rig(("mru.model", "model = 3"))})
case("rig", "mru-accuracy-unknown", RIG, "r.toml", "mru.accuracy", "1cm-1pct", files={
    "r.toml": _rig(("mru.accuracy", 'accuracy = "1cm-1pct"'))})
case("rig", "raos-missing-file", RIG, "r.toml", "vessel.raos", files={
    "r.toml": _rig(("vessel.raos", 'raos = "nowhere.csv"'))})
case("rig", "controller-unknown", RIG, "r.toml", "controller.name", files={
    "r.toml": _rig(("controller.name", 'name = "nope"'))})
case("rig", "tip-short", RIG, "r.toml", "vessel.tip_position", files={
    "r.toml": _rig(("vessel.tip_position", "tip_position = [1.0, 2.0]"))})
case("rig", "section-not-table", RIG, "r.toml", "winch", files={"r.toml": "winch = 3\n"})
case("rig", "folder", f"{SIM} --hs 2 --rig {{in}}", "is a folder")
case("rig", "name-too-long", f"{SIM} --hs 2 --rig {{in}}/{'n' * 300}.toml", "--rig",
     "305 bytes", "255")
case("rig", "tip-absurd", RIG, "r.toml", "vessel.tip_position", "1e+300", "[-500, 500]", files={
    "r.toml": _rig(("vessel.tip_position", "tip_position = [1e300, 0, 45]"))})
case("rig", "n-motors-huge", RIG, "r.toml", "winch.n_motors", "1..64",
     "100000000000000000000000", files={
         "r.toml": _rig(("winch.n_motors", "n_motors = 100000000000000000000000"))})
case("rig", "heave-period-tiny", RIG, "r.toml", "vessel.heave_period", "1e-09", "[2, 60] s",
     files={"r.toml": _rig(("vessel.raos", 'raos = "parametric"'),
                           ("vessel.heave_period", "heave_period = 1e-9"))})
case("rig", "live-period", "live --simulate --duration 1 --rig {in}/r.toml", "loop.period",
     files={"r.toml": _rig(("loop.period", "period = 0.02"), ("mru.rate", "rate = 50.0"))})

# issue 19.7: units in the rig, and plain numbers in a unit slip
case("rig", "supply-350", RIG, "r.toml", "winch.supply_pressure", "did you mean \"350 bar\"",
     "3.5e7 Pa", files={"r.toml": _rig(("winch.supply_pressure", "supply_pressure = 350"))})
case("rig", "both-in-bar", RIG, "r.toml", "winch.supply_pressure", "did you mean \"350 bar\"",
     files={"r.toml": _rig(("winch.supply_pressure", "supply_pressure = 350"),
                           ("winch.relief_pressure", "relief_pressure = 380"))})
case("rig", "load-100", RIG, "r.toml", "winch.load_mass", "did you mean \"100 t\"", files={
    "r.toml": _rig(("winch.load_mass", "load_mass = 100"))})
case("rig", "speed-m-per-min", RIG, "r.toml", "winch.max_speed", "\"62.5 m/min\"", files={
    "r.toml": _rig(("winch.max_speed", "max_speed = 62.5"))})
case("rig", "displacement-ml", RIG, "r.toml", "winch.motor_displacement", "\"355 ml/rev\"",
     files={"r.toml": _rig(("winch.motor_displacement", "motor_displacement = 355"))})
case("rig", "motor-rpm", RIG, "r.toml", "winch.max_motor_speed", "\"2000 rpm\"", files={
    "r.toml": _rig(("winch.max_motor_speed", "max_motor_speed = 2000"))})
case("rig", "pressure-in-m", RIG, "r.toml", "winch.supply_pressure", "'350 m'", "Pa",
     "\"350 bar\"", files={"r.toml": _rig(("winch.supply_pressure",
                                             'supply_pressure = "350 m"'))})
case("rig", "unknown-unit", RIG, "r.toml", "winch.supply_pressure", "'350 barr'", "Pa",
     files={"r.toml": _rig(("winch.supply_pressure", 'supply_pressure = "350 barr"'))})
case("rig", "displacement-no-angle", RIG, "r.toml", "winch.motor_displacement", "'355 ml'",
     "m^3/rad", files={"r.toml": _rig(("winch.motor_displacement",
                                        'motor_displacement = "355 ml"'))})
case("rig", "unit-out-of-range", RIG, "r.toml", "winch.supply_pressure", "'2000 bar'",
     "(2e8 Pa)", files={"r.toml": _rig(("winch.supply_pressure",
                                         'supply_pressure = "2000 bar"'))})

# issue 19.7: a sea steeper than DNV-RP-C205 sec. 3.5.5 allows
case("simulate", "steep-default-tp", f"{SIM} --hs 25", "--hs", "Tp 9 s", "1/15.9",
     "Tp >= 20.1 s")
case("simulate", "steep", f"{SIM} --hs 20 --tp 5", "--hs/--tp", "1/15 ", "Tp >= 17.9 s")
case("predict", "steep", "predict --hs 10 --tp 4", "--hs/--tp", "Tp >= 10.7 s")
case("live", "steep", f"{LIVE} --hs 10 --tp 4", "--hs/--tp", "Tp >= 10.7 s")

# criteria TOML (operability --criteria)
CRI = "operability --criteria {in}/c.toml"
case("criteria", "not-toml", CRI, "c.toml", "TOML", files={"c.toml": "[criteria\n"})
case("criteria", "unknown-key", CRI, "c.toml", "criteria.max_hs", files={
    "c.toml": _criteria("max_hs = 1.0")})
case("criteria", "nan", CRI, "c.toml", "criteria.max_residual_hs", files={
    "c.toml": _criteria("max_residual_hs = nan")})
case("criteria", "negative", CRI, "c.toml", "criteria.max_peak_residual", files={
    "c.toml": _criteria("max_peak_residual = -1.0")})
case("criteria", "text", CRI, "c.toml", "criteria.max_stroke", files={
    "c.toml": _criteria('max_stroke = "long"')})
case("criteria", "seeds-rule", CRI, "c.toml", "criteria.seeds_rule", files={
    "c.toml": _criteria('seeds_rule = "most"')})
case("criteria", "unknown-section", CRI, "c.toml", "[limits]", files={
    "c.toml": "[limits]\nmax_stroke = 1.0\n"})
case("criteria", "missing", "operability --criteria {in}/none.toml", "none.toml")

# scatter CSV (operability --scatter)
SCA = "operability --scatter {in}/s.csv"
case("scatter", "empty", SCA, "s.csv", "empty", files={"s.csv": ""})
case("scatter", "header-only", SCA, "s.csv", "header", files={"s.csv": SCATTER_HEAD})
case("scatter", "negative", SCA, "s.csv", "s.csv", "negative", files={
    "s.csv": SCATTER_OK.replace("2,5,30,10", "2,5,-30,10")})
case("scatter", "all-zero", SCA, "s.csv", "0", files={
    "s.csv": SCATTER_HEAD + "1,0,0,0\n2,0,0,0\n"})
case("scatter", "not-number", SCA, "s.csv", "s.csv", "lots", files={
    "s.csv": SCATTER_OK.replace("2,5,30,10", "2,5,lots,10")})
case("scatter", "nan-cell", SCA, "s.csv", "s.csv", "nan", files={
    "s.csv": SCATTER_OK.replace("2,5,30,10", "2,5,nan,10")})
case("scatter", "duplicate-bin", SCA, "s.csv", "duplicate", files={
    "s.csv": SCATTER_OK.replace("3,0,10,8", "2,0,10,8")})
case("scatter", "png", SCA, "s.csv", "s.csv", files={"s.csv": PNG})
case("scatter", "hs-absurd", SCA, "s.csv", "s.csv", files={
    "s.csv": SCATTER_OK.replace("3,0,10,8", "1e300,0,10,8")})
case("scatter", "count-absurd", SCA, "s.csv", "line 3, column 3", "1e308", "[0, 1e+09]",
     files={"s.csv": SCATTER_OK.replace("2,5,30,10", "2,5,1e308,10")})
case("scatter", "name-too-long", f"operability --scatter {{in}}/{'n' * 300}.csv", "--scatter",
     "304 bytes", "255")

# RAO CSV (simulate --rao-csv)
RAO = f"{SIM} --hs 2 --rao-csv {{in}}/r.csv"
case("rao", "missing", f"{SIM} --hs 2 --rao-csv {{in}}/nope.csv", "nope.csv")
case("rao", "empty", RAO, "r.csv", files={"r.csv": ""})
case("rao", "header-only", RAO, "r.csv", "no data rows", files={"r.csv": _rao(lambda r: r.clear())})
case("rao", "huge-heave", RAO, "r.csv", "heave_re", "line 3", files={
    "r.csv": _rao(_set(1, 2, "1e300"))})
case("rao", "huge-roll", RAO, "r.csv", "roll_im", "line 5", files={
    "r.csv": _rao(_set(3, 5, "-50"))})
case("rao", "nan", RAO, "r.csv", "line 2", files={"r.csv": _rao(_set(0, 2, "nan"))})
case("rao", "text", RAO, "r.csv", "line 4", files={"r.csv": _rao(_set(2, 3, "big"))})
case("rao", "not-grid", RAO, "r.csv", "grid", files={"r.csv": _rao(lambda r: r.pop())})
case("rao", "missing-column", RAO, "r.csv", "pitch_im", files={
    "r.csv": _rao(header="omega_rad_s,heading_deg,heave_re,heave_im,roll_re,roll_im,pitch_re,x")})
case("rao", "heading-range", RAO, "r.csv", "180", files={
    "r.csv": _rao(lambda r: [row.__setitem__(1, "170.0") for row in r if row[1] == "180.0"])})
case("rao", "omega-negative", RAO, "r.csv", "omega", files={
    "r.csv": _rao(lambda r: [row.__setitem__(0, "-0.2") for row in r if row[0] == "0.2"])})
case("rao", "omega-absurd", RAO, "r.csv", "omega", files={
    "r.csv": _rao(lambda r: [row.__setitem__(0, "1e300") for row in r if row[0] == "2.0"])})
case("rao", "png", RAO, "r.csv", files={"r.csv": PNG})


#: A case gets this long [s]: bad input is refused before any simulation starts.
CASE_LIMIT_S = 10.0


# memory estimates (the available memory pinned to 1 GiB by the test)
MEMORY: list[tuple[str, list[str], Files, tuple[str, ...]]] = [
    ("simulate-hours", f"{SIM} --hs 2 --hours 1000 --rig {{in}}/r.toml".split(),
     {"r.toml": _rig(("loop.period", "period = 0.0001"), ("mru.rate", "rate = 10000.0"),
                     ("loop.plant_step", "plant_step = 0.0001"))},
     ("--hours 1000", "memory", "1 GiB available", "samples")),
    ("simulate-traces", f"{SIM} --hs 2 --out {{out}} --format csv --rig {{in}}/r.toml".split(),
     {"r.toml": _rig(("loop.period", "period = 0.0001"), ("mru.rate", "rate = 10000.0"),
                     ("loop.plant_step", "plant_step = 0.0001"))},
     ("a run of 700 s", "memory", "samples of traces")),
    ("predict-train", "predict --hs 2 --train 1e5".split(), {},
     ("--train 100000", "memory", "1 GiB available")),
    ("operability-seeds", "operability --method time --seeds 1000".split(), {},
     ("--seeds 1000", "memory", "time-domain runs")),
]
for _cid, _argv, _files, _words in MEMORY:
    CASES.append(("memory", _cid, _argv, _files, _words))


# --- the test ------------------------------------------------------------------
def _materialise(folder: Path, files: Files) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, content in files.items():
        path = folder / name
        if callable(content):
            content(path)
        elif isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(str(content), encoding="utf-8")


@pytest.mark.parametrize(("group", "argv", "files", "words"),
                         [pytest.param(g, a, f, w, id=f"{g}-{c}") for g, c, a, f, w in CASES])
def test_bad_input(group: str, argv: list[str], files: Files, words: tuple[str, ...],
                   tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                   capsys: pytest.CaptureFixture[str]) -> None:
    inputs, work = tmp_path / "in", tmp_path / "work"
    _materialise(inputs, files)
    work.mkdir()
    monkeypatch.chdir(work)  # the default --out folders would land here
    if group == "memory":  # the estimate against a machine of 1 GiB available
        monkeypatch.setattr("heavecomp._budget.available_memory", lambda: 1 << 30)
    args = [a.replace("{in}", str(inputs)).replace("{out}", str(work / "out")) for a in argv]
    def too_slow(signum: int, frame: object) -> None:
        raise TimeoutError(f"no verdict within {CASE_LIMIT_S} s: validation comes too late")

    old = signal.signal(signal.SIGALRM, too_slow)
    signal.setitimer(signal.ITIMER_REAL, CASE_LIMIT_S)
    try:
        with pytest.raises(SystemExit) as exc:  # argparse's own errors exit from inside main
            raise SystemExit(main(args))
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.splitlines() if ln.strip()]
    assert exc.value.code == 2, (exc.value.code, cap.err[-2000:])
    assert "Traceback" not in cap.err and "Traceback" not in cap.out
    assert len(lines) == 1, lines
    line = lines[0]
    assert line.isprintable(), repr(line)  # no control bytes echoed to the terminal
    assert len(line) < 600, line
    for w in words:
        assert w in line, (w, line)
    assert not any(work.iterdir()), sorted(p.name for p in work.rglob("*"))


def test_case_count(capsys: pytest.CaptureFixture[str]) -> None:
    """The number of distinct cases per subcommand and reader (for the issue's note)."""
    ids = [(g, c) for g, c, *_ in CASES]
    assert len(set(ids)) == len(ids), "a case id is used twice"
    argvs = [(tuple(a), tuple(sorted((k, v if isinstance(v, str | bytes) else c)
                                     for k, v in f.items())))
             for _, c, a, f, _ in CASES]
    assert len(set(argvs)) == len(argvs), "two cases are the same input"
    count = collections.Counter(g for g, *_ in CASES)
    with capsys.disabled():
        print("\nbad-input cases: " + ", ".join(f"{g} {n}" for g, n in count.items())
              + f"; total {len(CASES)}")
    assert len(CASES) >= 90
