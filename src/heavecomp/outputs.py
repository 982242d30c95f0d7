"""A run's outputs a user can keep: the time series, the figures' data and the JSON.

:func:`write_run` writes into a folder, each file atomically (a temporary name, then a
rename), so that an interrupted run leaves no half-written file:

* ``timeseries.parquet`` (pyarrow, the ``io`` extra) or ``timeseries.csv``: one row per
  controller period, SI units in the column names;
* ``run.json``: the run's figures (the same object as ``simulate --json``);
* ``run.png``: crane tip, hook and residual over the run, the spool command below.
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


def _figure(path: Path, cols: dict[str, np.ndarray], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = cols["t_s"]
    fig, (a, b) = plt.subplots(2, 1, sharex=True, figsize=(10, 6),
                               gridspec_kw={"height_ratios": [2, 1]})
    a.plot(t, cols["tip_z_m"], lw=0.7, label="crane tip z")
    a.plot(t, cols["hook_y_m"], lw=0.7, label="winch payout y")
    a.plot(t, cols["residual_m"], lw=0.9, label="load's residual motion")
    a.set_ylabel("m")
    a.legend(loc="upper right", fontsize=8)
    a.set_title(title, fontsize=10)
    b.plot(t, cols["command"], lw=0.6, color="k")
    b.set_ylabel("spool command [-]")
    b.set_xlabel("t [s]")
    fig.tight_layout()
    _atomic(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    plt.close(fig)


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
        _figure(fig, cols, f"{summary.get('controller')} {summary.get('mode')}:"
                f" accuracy {summary.get('accuracy_pct', float('nan')):.2f} %")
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

