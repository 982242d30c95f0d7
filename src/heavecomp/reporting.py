"""Tables, CSV/JSON files and figures for reports (matplotlib imported lazily)."""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from heavecomp import __version__

__all__ = [
    "write_csv",
    "write_json",
    "paper_table",
    "print_table",
    "table_rows",
    "markdown_table",
    "read_csv",
    "plot_prediction_cases",
    "plot_compensation",
]

TABLE_COLUMNS = (
    "hs_m", "tp_s", "controller", "mean_pct", "worst_pct", "paper_pct",
    "information_limit_pct", "rms_efficiency_pct", "peak_residual_m", "residual_significant_m",
    "residual_drift_m", "max_stroke_m", "max_speed_m_per_min", "max_pressure_bar",
    "relief_fraction", "end_stop_fraction", "spool_saturation_fraction",
    "speed_limit_fraction", "stroke_guard_fraction", "limit_fraction", "ar_order", "seeds",
    "case", "mode",
)


def write_csv(path: Path, records: Sequence[dict[str, object]], columns: Sequence[str]) -> None:
    """Write ``records`` to ``path`` with the given column order (atomically: a temporary
    name, then a rename)."""
    from heavecomp._files import write_atomic

    def write(tmp: Path) -> None:
        with tmp.open("w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=list(columns), extrasaction="ignore")
            w.writeheader()
            for r in records:
                w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})

    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, write)


def write_json(path: Path, obj: object) -> None:
    """Write ``obj`` as indented JSON, stamped with the package version (atomically)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(obj, dict):
        obj = {"heavecomp_version": __version__, **obj}
    from heavecomp._files import write_text_atomic

    write_text_atomic(path, json.dumps(obj, indent=2, default=float) + "\n")


def paper_table(summary: Sequence[dict[str, object]], mode: str) -> list[dict[str, object]]:
    """Rows of Table 1 (speed) or Table 2 (displacement): one per case and controller."""
    return [r for r in summary if r["mode"] == mode]


def _cell(r: dict[str, object]) -> str:
    """'mean / worst (limits)': the accuracy over seeds and the time at any limit [%]."""
    lim = 100.0 * float(r["limit_fraction"])
    return f"{float(r['mean_pct']):.2f} / {float(r['worst_pct']):.2f} ({lim:.1f})"


def _metres_cell(r: dict[str, object]) -> str:
    """The load's residual significant height [m], then :func:`_cell` below it."""
    return f"{float(r['residual_significant_m']):.3f} m\n{_cell(r)}"


def table_rows(summary: Sequence[dict[str, object]], mode: str, controllers: Sequence[str],
               metres: bool = False) -> tuple[list[str], list[list[str]]]:
    """Header and rows of Table 1 (speed) or 2 (displacement): one row per sea state.

    Each controller's cell is 'mean / worst (limits)': the accuracy over the seeds
    [%] and the mean fraction of time at any limit [%]; the information limit
    (mean over seeds) and the paper's value stand beside them. With ``metres`` (the
    printed tables, not the README's or the CSVs') each cell leads with the load's
    residual significant height [m] (4 std, mean over seeds), and a column gives the
    uncompensated tip's significant height [m].
    """
    rows = [r for r in summary if r["mode"] == mode]
    cases = sorted({(float(r["hs_m"]), float(r["tp_s"])) for r in rows})
    header = ["h1/3 [m]", "Tp [s]", *(["tip sig. height [m]"] if metres else []),
              "paper [%]", "information limit [%]", *(f"{c}" for c in controllers)]
    cell = _metres_cell if metres else _cell
    out = []
    for hs, tp in cases:
        sel = {r["controller"]: r for r in rows
               if (float(r["hs_m"]), float(r["tp_s"])) == (hs, tp)}
        first = next(iter(sel.values()))
        tip = [f"{float(first.get('tip_significant_m', float('nan'))):.3f}"] if metres else []
        out.append([f"{hs:g}", f"{tp:g}", *tip, f"{float(first['paper_pct']):.2f}",
                    f"{float(first['information_limit_pct']):.2f}",
                    *(cell(sel[c]) if c in sel else "-" for c in controllers)])
    return header, out


def print_table(
    summary: Sequence[dict[str, object]], mode: str, title: str, controllers: Sequence[str]
) -> None:
    """Print one paper table with our results beside the paper's, using rich."""
    from rich.markup import escape
    from rich.table import Table

    from heavecomp._console import console as _console

    header, rows = table_rows(summary, mode, controllers, metres=True)
    acc = "Hc (speed accuracy)" if mode == "speed" else "Pc (displacement accuracy)"
    # escaped: rich would read "[m]" as a style tag and drop it
    t = Table(title=escape(title), caption=escape(
        f"{acc}; cells: the load's residual significant height [m] (4 std, mean over"
        " seeds), then the accuracy mean / worst over seeds [%] (time at any limit [%])"))
    for h in header:
        t.add_column(escape(h), justify="right")
    for row in rows:
        t.add_row(*(escape(c) for c in row))
    _console().print(t)


def markdown_table(summary: Sequence[dict[str, object]], mode: str,
                   controllers: Sequence[str]) -> str:
    """:func:`table_rows` as a Markdown table (README)."""
    header, rows = table_rows(summary, mode, controllers)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def read_csv(path: Path) -> list[dict[str, str]]:
    """Rows of a CSV written by :func:`write_csv` (values as strings)."""
    with path.open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _save(fig: object, path: Path) -> None:
    """``fig.savefig`` to ``path`` atomically (a temporary name, then a rename)."""
    from heavecomp._files import write_atomic

    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110))


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_prediction_cases(cases: Sequence[object], path: Path) -> None:
    """Fig. 4: training tail, 15 s forecast vs truth, and the forecast error, per case."""
    plt = _plt()
    fig, axes = plt.subplots(len(cases), 1, figsize=(9, 2.6 * len(cases)), squeeze=False)
    for ax, c in zip(axes[:, 0], cases, strict=True):
        n_show = min(len(c.train), int(round(20.0 / c.dt)))
        t_tr = (np.arange(-n_show, 0) + 1) * c.dt
        t_fc = (np.arange(len(c.forecast)) + 1) * c.dt
        ax.plot(t_tr, c.train[-n_show:], color="0.6", lw=1, label="training data (measured)")
        ax.plot(t_fc, c.truth, color="k", lw=1.2, label="true motion")
        ax.plot(t_fc, c.forecast, color="C3", lw=1.2, ls="--", label="AR forecast")
        ax.plot(t_fc, c.forecast - c.truth, color="C0", lw=0.8, label="forecast error")
        ax.axvline(0.0, color="0.3", lw=0.6)
        ax.set_title(f"{c.label}: AR({c.order}), 15 s forecast error {c.error * 100:.1f} %",
                     fontsize=10)
        ax.set_ylabel("crane-tip heave [m]")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time from end of 100 s training [s]")
    axes[0, 0].legend(fontsize=8, ncol=4, loc="upper left")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_compensation(
    t: np.ndarray,
    reference: np.ndarray,
    output: np.ndarray,
    title: str,
    ylabel: str,
    path: Path,
) -> None:
    """Fig. 6-9 / 11-14 style: crane-tip motion, compensation output and residual."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 3.2))
    ax.plot(t, reference, color="k", lw=1.1, label="crane tip P (before compensation)")
    ax.plot(t, output, color="C3", lw=1.0, ls="--", label="compensation output")
    ax.plot(t, reference - output, color="C0", lw=0.8, label="residual (load)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=3, loc="upper left")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_compare_bars(summary: Sequence[dict[str, object]], controllers: Sequence[str],
                      path: Path) -> None:
    """Bar chart: mean accuracy per sea state and controller, one panel per mode."""
    plt = _plt()
    modes = ("speed", "displacement")
    fig, axes = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True)
    for ax, mode in zip(axes, modes, strict=True):
        rows = [r for r in summary if r["mode"] == mode]
        cases = sorted({(r["hs_m"], r["case"]) for r in rows})
        width = 0.8 / len(controllers)
        for j, c in enumerate(controllers):
            vals = [next((r["mean_pct"] for r in rows if r["controller"] == c and r["case"] == k),
                         np.nan) for _, k in cases]
            ax.bar(np.arange(len(cases)) + (j - (len(controllers) - 1) / 2) * width,
                   np.clip(vals, 0, None), width, label=c)
        ax.set_ylim(0, 100)
        ax.set_ylabel(("Hc (eq. 29)" if mode == "speed" else "Pc (eq. 30)") + " [%]")
        ax.set_title(f"{mode} compensation, AHC-Bench (negative values drawn as 0)", fontsize=10)
        ax.set_xticks(np.arange(len(cases)), [f"{k}\nHs={h:g} m" for h, k in cases])
        ax.grid(axis="y", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, ncol=len(controllers), loc="lower center")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    _save(fig, path)
    plt.close(fig)


def plot_delay_sweep(records: Sequence[dict[str, object]], path: Path) -> None:
    """Accuracy against the loop dead time, one line per controller."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for c in dict.fromkeys(r["controller"] for r in records):
        rows = sorted((r for r in records if r["controller"] == c), key=lambda r: r["delay_s"])
        ax.plot([r["delay_s"] for r in rows], [max(r["mean_pct"], -20.0) for r in rows],
                marker="o", label=c)
    r0 = records[0]
    ax.set_xlabel("loop dead time tau [s]")
    ax.set_ylabel("Pc (eq. 30) [%]" if r0["mode"] == "displacement" else "Hc (eq. 29) [%]")
    ax.set_title(f"Delay sweep, {r0['mode']} mode, {r0['case']} Hs={r0['hs_m']:g} m"
                 f" Tp={r0['tp_s']:g} s (values below -20 % drawn at -20 %)", fontsize=10)
    ax.set_ylim(-20, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def print_delay_sweep(sweep: Sequence[dict[str, object]], delays: Sequence[float],
                      controllers: Sequence[str]) -> None:
    """The delay sweep of :func:`heavecomp.experiments.delay_sweep` as a terminal table."""
    from rich.table import Table

    from heavecomp._console import console as _console

    t = Table(title="Delay sweep (mean Pc [%] at S4 over seeds)")
    t.add_column("tau (s)", justify="right")
    for c in controllers:
        t.add_column(c, justify="right")
    for d in delays:
        vals = {r["controller"]: r["mean_pct"] for r in sweep if r["delay_s"] == d}
        t.add_row(f"{d:g}", *(f"{vals[c]:.1f}" for c in controllers))
    _console().print(t)


def print_robustness(robust: Sequence[dict[str, object]]) -> None:
    """:func:`heavecomp.experiments.robustness` as a terminal table: the mean and worst Pc
    of each model-error variant and controller over the sea states, and its loop margins."""
    from rich.table import Table

    from heavecomp._console import console as _console

    t = Table(title="Robustness: displacement Pc [%] (mean over sea states), loop stability")
    for col in ("variant", "controller", "mean Pc [%]", "worst Pc [%]", "stable",
                "gain margin x", "delay margin (s)"):
        t.add_column(col, justify="right")
    for v in dict.fromkeys(r["variant"] for r in robust):
        for c in dict.fromkeys(r["controller"] for r in robust):
            sel = [r for r in robust if r["variant"] == v and r["controller"] == c]
            acc = [float(r["accuracy_pct"]) for r in sel]
            t.add_row(str(v), str(c), f"{np.mean(acc):.2f}", f"{np.min(acc):.2f}",
                      "yes" if sel[0]["stable"] else "NO", f"{sel[0]['gain_margin_up']:.2f}",
                      f"{sel[0]['delay_margin_s']:.2f}")
    _console().print(t)


def print_noise_diagnosis(recs: Sequence[dict[str, object]]) -> None:
    """The table of :func:`heavecomp.experiments.noise_diagnosis`."""
    from rich.table import Table

    from heavecomp._console import console as _console

    t = Table(title="Diagnosis, seed 0: pid-smith-ar with and without the MRU noise")
    for col in ("h1/3 [m]", "Hc noisy [%]", "Hc noise-free [%]", "Pc noisy [%]",
                "Pc noise-free [%]"):
        t.add_column(col, justify="right")
    for rec in recs:
        t.add_row(f"{rec['hs_m']:g}", *(f"{rec[k]:.2f}" for k in (
            "speed_noisy_pct", "speed_noise_free_pct", "displacement_noisy_pct",
            "displacement_noise_free_pct")))
    _console().print(t)


def plot_paper_figures(data: object, out: Path) -> None:
    """Fig. 4 and the compensation figures of :func:`heavecomp.experiments.paper_figures`."""
    plot_prediction_cases(data.prediction_cases, out / "fig4_prediction.png")
    for f in data.compensation:
        speed = f["mode"] == "speed"
        name = "Hc" if speed else "Pc"
        plot_compensation(
            f["t"], f["reference"], f["output"],
            f"Fig. {f['number']}: {f['mode']} compensation, {f['controller']}, {f['case']}"
            f" h1/3={f['hs_m']:g} m Tp={f['tp_s']:g} s, seed 0: {name} ="
            f" {f['accuracy_pct']:.1f} %",
            "speed [m/s]" if speed else "displacement [m]",
            out / f"fig{f['number']}_{f['mode']}_{f['case']}.png")

