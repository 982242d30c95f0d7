"""A run's outputs a user can keep: the time series, the figures' data and the JSON.

:func:`write_run` writes into a folder, each file atomically (a temporary name, then a
rename), so that an interrupted run leaves no half-written file:

* ``timeseries.parquet`` (pyarrow, the ``io`` extra) or ``timeseries.csv``: one row per
  controller period, SI units in the column names;
* ``run.json``: the run's figures (the same object as ``simulate --json``);
* ``run.png``: led by the load's residual in metres beside the tip's and Pc or Hc by name
  (the title, with mode, sea or record, controller and rig); the whole run, a 60 s zoom
  and the spectra (Welch) of the tip and the residual.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from heavecomp._files import write_atomic as _atomic
from heavecomp._files import write_text_atomic
from heavecomp._validation import HeavecompInputError

__all__ = ["write_run", "write_prediction", "prepare_folder", "FORMATS", "timeseries_columns"]

FORMATS = ("parquet", "csv")


def timeseries_columns(traces: Any, motion: Any, scenario: Any) -> dict[str, np.ndarray]:
    """The run's series by column name (SI units in the names)."""
    n = traces.y.shape[0]
    t = np.arange(n) * traces.dt
    td = t - scenario.system.delay  # the operator's travel as delivered
    op = np.where(td >= scenario.t_on, scenario.operator_speed * (td - scenario.t_on), 0.0)
    return {
        "t_s": t,
        "tip_z_m": np.asarray(motion.z),
        "tip_vz_m_per_s": np.asarray(motion.vz),
        "mru_z_m": np.asarray(motion.z_meas),
        "mru_heave_m": np.asarray(motion.z_meas),
        **_mru_outputs(motion),
        "hook_y_m": traces.y,
        "hook_v_m_per_s": traces.v,
        "residual_m": np.asarray(motion.z) - (traces.y - op),
        "command": traces.u,
        "load_pressure_pa": traces.p,
        "peak_pressure_pa": traces.p_peak,
        "peak_speed_m_per_s": traces.v_peak,
        "limit_flags": traces.flags.astype(np.uint8),
    }


def _mru_outputs(motion: Any) -> dict[str, np.ndarray]:
    """The inertial MRU's rate and acceleration outputs, where the motion has them."""
    out = {}
    for key, name in (("mru_heave_rate_m_per_s", "mru_rate"),
                      ("mru_accel_m_per_s2", "mru_accel")):
        a = getattr(motion, name, None)
        if a is not None:
            out[key] = np.asarray(a)
    return out


def _write_parquet(path: Path, cols: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise HeavecompInputError(
            "--format parquet needs pyarrow: pip install 'heavecomp[io]', or give --format csv"
        ) from None
    table = pa.table(cols).replace_schema_metadata({"heavecomp": json.dumps(meta)})
    _atomic(path, lambda tmp: pq.write_table(table, tmp))


def _write_csv(path: Path, cols: dict[str, np.ndarray]) -> None:
    names = list(cols)
    data = np.column_stack([cols[k].astype(float) for k in names])

    def write(tmp: Path) -> None:
        np.savetxt(tmp, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")

    _atomic(path, write)


def _figure(path: Path, cols: dict[str, np.ndarray], summary: dict[str, Any],
            t_metric: float) -> None:
    """``run.png``: the whole run, a 60 s zoom about the largest residual, the spectra."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.signal import welch

    t, z, y, r = cols["t_s"], cols["tip_z_m"], cols["hook_y_m"], cols["residual_m"]
    dt = float(t[1] - t[0])
    w = t >= t_metric - 1e-9
    fig = plt.figure(figsize=(11, 8.5))
    grid = fig.add_gridspec(3, 1, height_ratios=[1, 1, 1.1])
    whole, zoom, spec = (fig.add_subplot(grid[i]) for i in range(3))
    for ax in (whole, zoom):
        ax.plot(t, z, lw=0.6, color="tab:blue", label="crane tip z (uncompensated)")
        ax.plot(t, r, lw=0.7, color="tab:red", label="load's residual z - y")
        ax.axvspan(t[0], t_metric, color="0.9", lw=0)
        ax.set_ylabel("m")
        ax.grid(alpha=0.3)
    zoom.plot(t, y, lw=0.6, color="tab:green", ls="--", label="winch payout y")
    whole.set_title("whole run (grey: before the metric window; before engagement the residual"
                    " is the tip's motion)", fontsize=9, loc="left")
    whole.legend(loc="upper right", fontsize=8, ncol=2)
    k = int(np.flatnonzero(w)[0] + np.argmax(np.abs(r[w])))  # the largest |residual|
    t0 = float(np.clip(t[k] - 30.0, t_metric, max(t_metric, t[-1] - 60.0)))
    zoom.set_xlim(t0, t0 + 60.0)
    sl = (t >= t0) & (t <= t0 + 60.0)
    lo, hi = min(z[sl].min(), r[sl].min()), max(z[sl].max(), y[sl].max(), r[sl].max())
    zoom.set_ylim(lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    zoom.set_title("60 s zoom about the largest |residual|", fontsize=9, loc="left")
    zoom.legend(loc="upper right", fontsize=8, ncol=3)
    zoom.set_xlabel("t [s]")
    n = int(np.count_nonzero(w))
    nper = min(n, int(round(200.0 / dt)))  # 200 s segments: 0.005 Hz resolution
    top = 0.0
    for x, label, color in ((z, "crane tip", "tab:blue"), (r, "residual", "tab:red")):
        f, pxx = welch(x[w], fs=1.0 / dt, nperseg=nper)
        spec.loglog(f[1:], pxx[1:], lw=0.8, color=color, label=label)
        top = max(top, float(pxx[1:].max()))
    spec.set_xlim(max(1.0 / (nper * dt), 0.01), min(10.0, 0.5 / dt))  # the wave band and up
    spec.set_ylim(top * 1e-8, top * 3.0)  # eight decades: rounding floors left out
    spec.set_xlabel("frequency [Hz]")
    spec.set_ylabel("PSD [m²/Hz]")
    spec.set_title(f"spectra over the metric window (Welch, {nper * dt:.0f} s segments)",
                   fontsize=9, loc="left")
    spec.grid(alpha=0.3, which="both")
    spec.legend(loc="upper right", fontsize=8)
    fig.suptitle(_figure_title(summary), fontsize=10, x=0.01, ha="left")
    fig.tight_layout()
    _atomic(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)


def _figure_title(summary: dict[str, Any]) -> str:
    """Two lines: the residual in metres beside the tip and Pc or Hc, then what ran."""
    def m(key: str) -> str:
        v = summary.get(key)
        return "n/a" if v is None else f"{v:.3f} m"

    speed = summary.get("mode") == "speed"
    acc = summary.get("accuracy_pct")
    name = "Hc (speed accuracy)" if speed else "Pc (displacement accuracy)"
    first = (f"load residual: significant height {m('residual_significant_height_m')},"
             f" largest height {m('residual_max_height_m')}; uncompensated tip: significant"
             f" height {m('tip_significant_m')}; {name} "
             + ("n/a" if acc is None else f"{acc:.2f} %"))
    if summary.get("motion_file"):
        sea = (f"record {Path(str(summary['motion_file'])).name} (estimated Hs"
               f" {summary.get('hs_m', float('nan')):.2f} m, Tp {summary.get('tp_s', 0):.1f} s)")
    else:
        sea = (f"sea Hs {summary.get('hs_m', float('nan')):g} m, Tp"
               f" {summary.get('tp_s', float('nan')):g} s ({summary.get('spectrum', '?')})")
    rig = summary.get("rig") or {}
    source = str(rig.get("source", "built-in"))
    rig_name = "built-in" if source == "built-in" else Path(source).name
    bench = f", {summary['benchmark']}" if summary.get("benchmark") else ""
    second = (f"{summary.get('mode')} mode, {sea}, controller {summary.get('controller')},"
              f" rig {rig_name}{bench}, seed {summary.get('seed')}")
    return f"{first}\n{second}"


def write_run(out: Path, summary: dict[str, Any], traces: Any = None, motion: Any = None,
              scenario: Any = None, fmt: str = "parquet") -> list[Path]:
    """Write a run's files into folder ``out`` (created); returns the paths written.

    Without ``traces`` (a long run, whose traces are never held) only ``run.json`` is
    written.

    Raises
    ------
    HeavecompInputError
        One line if the folder cannot be created or written, or pyarrow is missing.
    """
    if fmt not in FORMATS:
        raise HeavecompInputError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    prepare_folder(out)
    written = []
    if traces is not None:
        cols = timeseries_columns(traces, motion, scenario)
        series = out / f"timeseries.{fmt}"
        if fmt == "parquet":
            _write_parquet(series, cols, summary)
        else:
            _write_csv(series, cols)
        written.append(series)
        fig = out / "run.png"
        _figure(fig, cols, summary, scenario.t_metric)
        written.append(fig)
    path = out / "run.json"
    write_text_atomic(path, json.dumps(summary, indent=2) + "\n")
    written.append(path)
    return written


def prepare_folder(out: Path, option: str = "--out") -> None:
    """``out`` created and writable, or one line (call it before the work, so that no
    result is lost to a bad folder); ``option`` names it in the line.

    The path is checked first (:func:`heavecomp._validation.require_output_path`: a name
    too long, a file where the folder goes)."""
    from heavecomp._validation import require_output_path, show_path

    require_output_path(option, out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HeavecompInputError(f"cannot create output folder {show_path(out)}:"
                                  f" {exc.strerror}; choose another {option}") from None
    if not os.access(out, os.W_OK):
        raise HeavecompInputError(f"output folder {show_path(out)} is not writable; choose"
                                  f" another {option}")


def write_prediction(out: Path, summary: dict[str, Any], case: Any = None) -> list[Path]:
    """``predict --out``: ``forecast.csv`` (training tail, forecast and truth), the Fig. 4
    figure ``fig4.png`` and ``predict.json``, each written atomically; without ``case``
    (a rolling run) the JSON alone."""
    from heavecomp import reporting

    prepare_folder(out)
    written = []
    if case is not None:
        n_tr = len(case.train)
        t = np.concatenate([(np.arange(-n_tr, 0) + 1) * case.dt,
                            (np.arange(len(case.forecast)) + 1) * case.dt])
        nan = np.full(n_tr, np.nan)
        cols = {
            "t_from_forecast_start_s": t,
            "measured_m": np.concatenate([case.train, np.full(len(case.forecast), np.nan)]),
            "forecast_m": np.concatenate([nan, case.forecast]),
            "truth_m": np.concatenate([nan, case.truth]),
        }
        path = out / "forecast.csv"
        _write_csv(path, cols)
        fig = out / "fig4.png"
        _atomic(fig, lambda tmp: reporting.plot_prediction_cases([case], tmp))
        written += [path, fig]
    path = out / "predict.json"
    write_text_atomic(path, json.dumps(summary, indent=2) + "\n")
    return [*written, path]

