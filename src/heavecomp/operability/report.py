"""The HTML report of an operability study (issue 10, item 4): one self-contained file.

:func:`write_report` renders a :class:`~heavecomp.operability.study.StudyResult` as
``DIR/report.html`` and writes the same figures as PNG files to ``DIR/figures/``. The
HTML needs no network when it is viewed: the figures are embedded as base64 PNG data
URIs, the CSS is inline and the only script is a short inline self-check.

What it holds:

* a header: heavecomp's version, the study id, the method, mode, seeds, run length,
  wall time, the time-domain runs and how many a resumed campaign found on disk;
* the operability [%] per controller, per heading and overall (a table; "overall" is
  the mean over controllers, as in ``--json``);
* the operability map: Hs x Tp per controller and heading, operable or not, the cell's
  probability as the area of a dot (filled where the time domain gave the verdict);
* a polar plot of the operability over the headings, per controller;
* the limiting-criterion map: which criterion fails first in each cell;
* spectral vs time: each time-domain run's figure against the spectral figure of its
  cell, with the 1:1 line and the criterion's limit, and the table of disagreements;
* a few residual time series;
* the rig, the criteria (:meth:`heavecomp.operability.criteria.Criteria.to_toml`), the
  scatter diagram's source and the period note.

Every figure is an ``<img>`` in a ``<figure data-figure="NAME">``; the count is in
``<meta name="heavecomp-figures">``. On load, the inline script sets
``document.body.dataset.imagesOk`` to the number of images that decoded (natural width
> 0) and logs a console error for each one that did not, so that a headless browser
can check the rendering (``tests/test_report.py``). matplotlib is imported on first
use (Agg backend, :func:`heavecomp.reporting._plt`).
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import struct
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from heavecomp._files import write_atomic, write_text_atomic
from heavecomp._validation import HeavecompInputError

if TYPE_CHECKING:
    from heavecomp.operability.study import StudyResult

__all__ = ["write_report", "FIGURE_NAMES", "COMPARED_FIGURES"]

#: the report's figures, in the page's order (one with nothing to show is left out)
FIGURE_NAMES = ("operability_polar", "operability_map", "limiting_map", "spectral_vs_time",
                "residual_series")

#: the run figures compared between the two methods (ROW_FIELDS names)
COMPARED_FIGURES = ("residual_hs_m", "peak_residual_m", "max_stroke_m", "max_speed_fraction")

_DPI = 100
_MAX_COLUMNS = 6  # headings per row of panels; more wrap onto further rows
_MAX_SERIES = 6
_MAX_TABLE_ROWS = 200
_OPERABLE, _NOT_OPERABLE, _NOT_JUDGED = "#1b9e77", "#d95f02", "#e8e8e8"
_OPERABLE_PALE = "#d5efe4"
# Okabe-Ito (colour-blind safe; Tol's wine for its vermillion, too close to "not
# operable"), one per criterion, in the criteria's order
_CRITERION_COLOURS = ("#E69F00", "#56B4E9", "#CC79A7", "#0072B2", "#882255", "#F0E442",
                      "#999999", "#000000")
_CRITERION_LABELS = {"max_residual_hs": "residual Hs", "max_peak_residual": "peak residual",
                     "max_end_stop_fraction": "end stop", "max_relief_fraction": "relief valves",
                     "max_speed_fraction": "hook speed", "max_stroke": "stroke"}
_FIGURE_LABELS = {"residual_hs_m": "residual Hs [m]", "peak_residual_m": "peak residual [m]",
                  "max_stroke_m": "stroke [m]", "max_speed_fraction": "hook speed / limit [-]",
                  "end_stop_fraction": "end-stop fraction [-]",
                  "relief_fraction": "relief fraction [-]", "accuracy": "accuracy [-]"}


@dataclass(frozen=True)
class _Figure:
    name: str
    caption: str
    png: bytes

    @property
    def size(self) -> tuple[int, int]:
        """Width and height [px], from the PNG's IHDR chunk."""
        return struct.unpack(">II", self.png[16:24])


def write_report(result: StudyResult, out_dir: Path) -> Path:
    """Write ``out_dir/report.html`` and its figures as ``out_dir/figures/NAME.png``.

    Parameters
    ----------
    result : StudyResult
        The study (:class:`heavecomp.operability.study.StudyResult`).
    out_dir : pathlib.Path
        The folder (created if missing). Files are written atomically (temp name, then
        rename), the figures first and ``report.html`` last.

    Returns
    -------
    pathlib.Path
        The path of ``report.html``.

    Raises
    ------
    HeavecompInputError
        One line if ``out_dir`` cannot be created or written.
    """
    from heavecomp.reporting import _plt

    out_dir = Path(out_dir)
    fig_dir = out_dir / "figures"
    try:
        fig_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HeavecompInputError(f"cannot create {fig_dir}: {exc.strerror}; choose a"
                                  " writable folder") from None
    plt = _plt()
    figures = []
    for name, caption, build in _BUILDERS:
        fig = build(result, plt)
        if fig is None:
            continue
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=_DPI)
        plt.close(fig)
        png = buf.getvalue()
        write_atomic(fig_dir / f"{name}.png", lambda tmp, data=png: tmp.write_bytes(data))
        figures.append(_Figure(name, caption, png))
    path = out_dir / "report.html"
    write_text_atomic(path, _html(result, figures))
    return path


# -- the cells as grids ----------------------------------------------------------------
def _hkey(heading: float) -> float:
    return round(float(heading), 6)


def _edges(centres: np.ndarray) -> np.ndarray:
    """Bin edges halfway between centres (the end bins as wide as their neighbours)."""
    c = np.asarray(centres, dtype=float)
    if c.size == 1:
        return np.array([0.9 * c[0], 1.1 * c[0]])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])


def _cell_grids(result: StudyResult) -> dict[tuple[str, float], dict[tuple[int, int], Any]]:
    """(controller, heading) -> {(i_hs, j_period): CellVerdict}."""
    out: dict[tuple[str, float], dict[tuple[int, int], Any]] = {}
    for c in result.cells:
        out.setdefault((c.controller, _hkey(c.heading_deg)), {})[(c.i_hs, c.j_period)] = c
    return out


def _criteria_names(result: StudyResult) -> list[str]:
    """The criteria in their own order, then any other limiting name the cells give."""
    try:
        names = list(result.criteria.limits())
    except AttributeError:
        names = []
    extra = sorted({c.limiting for c in result.cells if c.limiting and c.limiting not in names})
    return names + extra


def _limit_of_figure(criteria: Any) -> dict[str, float]:
    """Run figure (``residual_hs_m``, ...) -> its criterion's limit."""
    if not is_dataclass(criteria):
        return {}
    return {f.metadata["row"]: float(getattr(criteria, f.name)) for f in fields(criteria)
            if f.metadata.get("row")}


def _period_label(result: StudyResult) -> str:
    kind = getattr(result.scatter, "period_kind", "tp")
    return "Tz [s]" if kind == "tz" else "Tp [s]"


def _panels(result: StudyResult, plt: Any) -> tuple[Any, dict[tuple[str, float], Any]]:
    """A grid of small panels: a block of rows per controller, headings across.

    Up to :data:`_MAX_COLUMNS` headings a row; more wrap onto further rows of the same
    controller's block (balanced), so that 12 headings x 2 controllers stay legible.
    """
    headings = [_hkey(h) for h in result.headings_deg]
    blocks = max(1, math.ceil(len(headings) / _MAX_COLUMNS))  # rows per controller
    ncols = max(1, math.ceil(len(headings) / blocks))  # balanced: 8 headings are 4 + 4
    nrows = max(1, len(result.controllers)) * blocks
    width, height = 0.75 + 2.15 * ncols, 1.0 + 1.95 * nrows  # [in]
    fig, axes = plt.subplots(nrows, ncols, figsize=(width, height), sharex=True, sharey=True,
                             squeeze=False)
    # a fixed layout (axes about 1.7 x 1.5 in): tight_layout would draw 24 panels once more
    fig.subplots_adjust(left=0.7 / width, right=1.0 - 0.05 / width, bottom=0.45 / height,
                        top=1.0 - 0.55 / height, wspace=0.12, hspace=0.3)
    where: dict[tuple[str, float], Any] = {}
    for k, ctrl in enumerate(result.controllers):
        for m, h in enumerate(headings):
            ax = axes[k * blocks + m // ncols, m % ncols]
            where[(ctrl, h)] = ax
            if m % ncols == 0:
                ax.set_ylabel(f"{ctrl}\nHs [m]", fontsize=8)
    sc = result.scatter
    axes[0, 0].set_xticks(_thin(sc.period))  # shared: ticks at bin centres, at most 6
    axes[0, 0].set_yticks(_thin(sc.hs))
    for ax in axes.flat:
        if ax not in where.values():
            ax.set_visible(False)
        ax.tick_params(labelsize=7)
    for col in range(ncols):  # the lowest panel of each column carries the period axis
        ax = next(a for a in axes[::-1, col] if a.get_visible())
        ax.tick_params(labelbottom=True)
        ax.set_xlabel(_period_label(result), fontsize=8)
    return fig, where


def _thin(centres: np.ndarray, most: int = 6) -> np.ndarray:
    """Every k-th bin centre, so that at most ``most`` remain."""
    c = np.asarray(centres, dtype=float)
    return c[:: max(1, math.ceil(c.size / most))]


def _pct(result: StudyResult, controller: str, heading: float) -> float:
    per = result.per_heading_pct.get(controller, {})
    for h, v in per.items():
        if _hkey(h) == heading:
            return float(v)
    return math.nan


def _dots(ax: Any, result: StudyResult, cells: Mapping[tuple[int, int], Any]) -> None:
    """The cells' probabilities as dot areas; filled where the time domain judged."""
    sc = result.scatter
    p_max = float(np.max(sc.probability)) if np.size(sc.probability) else 0.0
    if p_max <= 0.0 or not cells:
        return
    # a panel's axes are about 1.7 x 1.5 in (:func:`_panels`): a cell's smaller side [pt]
    cell_pt = 72.0 * min(1.7 / len(sc.period), 1.5 / len(sc.hs))
    s_max = (0.7 * cell_pt) ** 2  # the most probable cell's dot [pt^2]
    for source, face in (("spectral", "none"), ("time", "k")):
        sel = [c for c in cells.values() if c.source == source and c.probability > 0.0]
        if sel:
            ax.scatter([c.tp for c in sel], [c.hs for c in sel],
                       s=[s_max * c.probability / p_max for c in sel], facecolors=face,
                       edgecolors="k", linewidths=0.5)


def _fig_operability_map(result: StudyResult, plt: Any) -> Any:
    from matplotlib.colors import ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if not result.cells:
        return None
    sc = result.scatter
    xe, ye = _edges(sc.period), _edges(sc.hs)
    cmap = ListedColormap([_NOT_OPERABLE, _OPERABLE]).with_extremes(bad=_NOT_JUDGED)
    grids = _cell_grids(result)
    fig, where = _panels(result, plt)
    for (ctrl, h), ax in where.items():
        cells = grids.get((ctrl, h), {})
        z = np.full((len(sc.hs), len(sc.period)), np.nan)
        for (i, j), c in cells.items():
            z[i, j] = 1.0 if c.operable else 0.0
        ax.pcolormesh(xe, ye, np.ma.masked_invalid(z), cmap=cmap, vmin=0.0, vmax=1.0,
                      edgecolors="white", linewidth=0.3)
        _dots(ax, result, cells)
        pct = _pct(result, ctrl, h)
        ax.set_title(f"{h:.4g}°" + ("" if math.isnan(pct) else f"  {pct:.1f} %"), fontsize=8,
                     y=1.0, pad=3)  # a fixed y: matplotlib skips re-placing 24 titles
    handles = [Patch(color=_OPERABLE, label="operable"),
               Patch(color=_NOT_OPERABLE, label="not operable"),
               Patch(color=_NOT_JUDGED, label="not judged"),
               Line2D([], [], ls="", marker="o", mfc="none", mec="k",
                      label="probability (dot area), spectral verdict"),
               Line2D([], [], ls="", marker="o", mfc="k", mec="k",
                      label="time-domain verdict")]
    fig.legend(handles=handles, loc="upper center", ncol=5, fontsize=8, frameon=False)
    return fig


def _fig_limiting_map(result: StudyResult, plt: Any) -> Any:
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    if not result.cells:
        return None
    sc = result.scatter
    xe, ye = _edges(sc.period), _edges(sc.hs)
    names = _criteria_names(result)
    colours = [_OPERABLE_PALE] + [_CRITERION_COLOURS[k % len(_CRITERION_COLOURS)]
                                  for k in range(len(names))]
    code = {None: 0, **{n: k + 1 for k, n in enumerate(names)}}
    cmap = ListedColormap(colours).with_extremes(bad=_NOT_JUDGED)
    grids = _cell_grids(result)
    fig, where = _panels(result, plt)
    for (ctrl, h), ax in where.items():
        z = np.full((len(sc.hs), len(sc.period)), np.nan)
        for (i, j), c in grids.get((ctrl, h), {}).items():
            z[i, j] = code[c.limiting if not c.operable else None]
        ax.pcolormesh(xe, ye, np.ma.masked_invalid(z), cmap=cmap, vmin=-0.5,
                      vmax=len(colours) - 0.5, edgecolors="white", linewidth=0.3)
        ax.set_title(f"{h:.4g}°", fontsize=8, y=1.0, pad=3)
    used = {c.limiting for c in result.cells if not c.operable}
    handles = [Patch(color=_OPERABLE_PALE, label="operable"),
               Patch(color=_NOT_JUDGED, label="not judged")]
    handles += [Patch(color=colours[code[n]], label=_CRITERION_LABELS.get(n, n))
                for n in names if n in used]
    fig.legend(handles=handles, loc="upper center", ncol=min(len(handles), 8), fontsize=8,
               frameon=False)
    return fig


def _fig_polar(result: StudyResult, plt: Any) -> Any:
    if not result.per_heading_pct or not result.headings_deg:
        return None
    fig = plt.figure(figsize=(5.6, 5.2))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("S")  # 0° following seas at the bottom, 180° head seas on top
    ax.set_theta_direction(-1)
    headings = sorted(_hkey(h) for h in result.headings_deg)
    gaps = np.diff(headings + [headings[0] + 360.0])
    closed = len(headings) >= 3 and gaps[-1] <= 1.5 * float(np.median(gaps[:-1]))
    for k, ctrl in enumerate(result.controllers):
        pct = [_pct(result, ctrl, h) for h in headings]
        th = list(headings) + ([headings[0]] if closed else [])
        r = pct + ([pct[0]] if closed else [])
        total = result.operability_pct.get(ctrl, math.nan)
        ax.plot(np.radians(th), r, marker="o", ms=4, lw=1.4, color=f"C{k}",
                label=f"{ctrl} ({total:.1f} % over all headings)")
    ax.set_ylim(0.0, 100.0)
    ax.set_yticks([25, 50, 75, 100])
    ax.set_yticklabels(["25 %", "50 %", "75 %", "100 %"], fontsize=7)
    ax.set_rlabel_position(112.5)  # the radial labels between the 90° and 120° spokes
    ax.set_xticks(np.radians(np.arange(0, 360, 30)))
    ax.tick_params(labelsize=8)
    ax.set_title("operability over headings (0° following, 180° head seas)", fontsize=9)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.06), fontsize=8, frameon=False)
    fig.tight_layout()
    return fig


def _pairs(result: StudyResult, figure: str) -> dict[str, tuple[list[float], list[float]]]:
    """Per controller: (spectral, time) values of ``figure``, one pair per time run."""
    spectral = {(r["controller"], _hkey(r["heading_deg"]), r["i_hs"], r["j_period"]):
                r[figure] for r in result.spectral if figure in r}
    out: dict[str, tuple[list[float], list[float]]] = {}
    for r in result.time:
        key = (r["controller"], _hkey(r["heading_deg"]), r["i_hs"], r["j_period"])
        if key in spectral and figure in r:
            xs, ys = out.setdefault(r["controller"], ([], []))
            xs.append(float(spectral[key]))
            ys.append(float(r[figure]))
    return out


def _fig_spectral_vs_time(result: StudyResult, plt: Any) -> Any:
    data = {f: _pairs(result, f) for f in COMPARED_FIGURES}
    data = {f: d for f, d in data.items() if d}
    if not data:
        return None
    limits = _limit_of_figure(result.criteria)
    fig, axes = plt.subplots(1, len(data), figsize=(3.3 * len(data), 3.4), squeeze=False)
    for ax, (figure, per_ctrl) in zip(axes[0], data.items(), strict=True):
        values = [v for xs, ys in per_ctrl.values() for v in (*xs, *ys) if math.isfinite(v)]
        lim = figure in limits and limits[figure]
        hi = max([*values, lim or 0.0, 1e-12]) * 1.08
        for ctrl, (xs, ys) in per_ctrl.items():
            k = list(result.controllers).index(ctrl) if ctrl in result.controllers else 0
            ax.scatter(xs, ys, s=12, alpha=0.75, color=f"C{k}", label=ctrl)
        ax.plot([0.0, hi], [0.0, hi], color="0.3", lw=0.8, label="1:1")
        if lim:
            ax.axvline(lim, color="C3", ls="--", lw=0.8, label="limit")
            ax.axhline(lim, color="C3", ls="--", lw=0.8)
        ax.set_xlim(0.0, hi)
        ax.set_ylim(0.0, hi)
        ax.set_aspect("equal")
        label = _FIGURE_LABELS.get(figure, figure)
        ax.set_xlabel(f"spectral {label}", fontsize=8)
        ax.set_ylabel(f"time domain {label}", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def _fig_residual_series(result: StudyResult, plt: Any) -> Any:
    series = [s for s in result.series if len(s.get("t", ())) > 1][:_MAX_SERIES]
    if not series:
        return None
    peak = _limit_of_figure(result.criteria).get("peak_residual_m")
    fig, axes = plt.subplots(len(series), 1, figsize=(10, 1.75 * len(series) + 0.5),
                             squeeze=False)
    for ax, s in zip(axes[:, 0], series, strict=True):
        t, res = np.asarray(s["t"], dtype=float), np.asarray(s["residual"], dtype=float)
        ax.plot(t, res, lw=0.7, color="C0")
        if peak:
            for sign in (1.0, -1.0):
                ax.axhline(sign * peak, color="C3", ls="--", lw=0.7)
        seed = f", seed {s['seed']}" if "seed" in s else ""
        ax.set_title(f"{s.get('controller', '')}, heading {float(s.get('heading_deg', 0)):g}°,"
                     f" Hs {float(s.get('hs', math.nan)):g} m, Tp {float(s.get('tp', math.nan)):g}"
                     f" s{seed}", fontsize=8)
        ax.set_ylabel("residual [m]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]", fontsize=8)
    fig.tight_layout()
    return fig


_Builder = Callable[["StudyResult", Any], Any]
_BUILDERS: tuple[tuple[str, str, _Builder], ...] = (
    ("operability_polar", "Probability-weighted operability over the headings.", _fig_polar),
    ("operability_map",
     "Operability per controller (rows) and heading (panels): each Hs x period cell"
     " operable or not; the dot's area is the cell's probability, filled where the"
     " time domain gave the verdict. A panel's title gives its heading and operability.",
     _fig_operability_map),
    ("limiting_map",
     "The limiting criterion of each cell that is not operable (the one with the worst"
     " value / limit ratio), per controller and heading.", _fig_limiting_map),
    ("spectral_vs_time",
     "Each time-domain run's figure against the spectral figure of its cell; on the"
     " 1:1 line the methods agree, the dashed lines are the criterion's limit.",
     _fig_spectral_vs_time),
    ("residual_series", "Residual hook motion of a few runs; dashed: the peak-residual"
     " limit.", _fig_residual_series),
)


# -- HTML --------------------------------------------------------------------------------
_CSS = """
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;color:#222;
  margin:0 auto;max-width:1400px;padding:0 24px 48px}
h1{font-size:24px;margin:24px 0 4px}h2{font-size:19px;margin:32px 0 8px;
  border-bottom:1px solid #ddd;padding-bottom:4px}h3{font-size:15px;margin:18px 0 6px}
table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ddd;padding:3px 8px;
  text-align:right;font-variant-numeric:tabular-nums}th{background:#f4f4f4}
td.l,th.l{text-align:left}table.meta td{text-align:left}
figure{margin:12px 0}figure img{max-width:100%;height:auto;display:block}
figcaption{color:#555;font-size:13px;margin-top:4px}
pre{background:#f7f7f7;border:1px solid #e4e4e4;padding:8px 12px;overflow-x:auto;
  font-size:12px}nav a{margin-right:14px}.note{color:#555}
.scroll{max-height:460px;overflow-y:auto;display:inline-block;border-bottom:1px solid #ddd}
"""

_SCRIPT = """
window.addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images), ok = 0;
  imgs.forEach(function (img) {
    if (img.complete && img.naturalWidth > 0) { ok += 1; }
    else { console.error("heavecomp report: figure did not render: " + img.alt); }
  });
  document.body.dataset.imagesOk = String(ok);
});
"""


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _fmt(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        return "—" if math.isnan(v) else f"{float(v):.4g}"
    if isinstance(v, Mapping):
        return ", ".join(f"{k} {_fmt(x)}" for k, x in v.items())
    if isinstance(v, list | tuple):
        return ", ".join(_fmt(x) for x in v)
    return str(v)


def _table(header: Sequence[str], rows: Iterable[Sequence[Any]], left: int = 1) -> str:
    """An HTML table; the first ``left`` columns left-aligned, values through :func:`_fmt`."""
    out = ["<table><tr>" + "".join(f'<th{" class=l" if k < left else ""}>{_e(h)}</th>'
                                   for k, h in enumerate(header)) + "</tr>"]
    for row in rows:
        out.append("<tr>" + "".join(f'<td{" class=l" if k < left else ""}>{_e(_fmt(v))}</td>'
                                    for k, v in enumerate(row)) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _toml_like(d: Mapping[str, Any]) -> str:
    """A nested mapping as TOML-like text: top-level values, then one [table] each."""
    def val(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.6g}"
        return json.dumps(v, default=str)

    lines = [f"{k} = {val(v)}" for k, v in d.items() if not isinstance(v, Mapping)]
    for k, v in d.items():
        if isinstance(v, Mapping):
            lines += ["", f"[{k}]"] + [f"{kk} = {val(vv)}" for kk, vv in v.items()]
    return "\n".join(lines).strip() + "\n"


def _figure_html(f: _Figure) -> str:
    w, h = f.size
    data = base64.b64encode(f.png).decode("ascii")
    return (f'<figure data-figure="{_e(f.name)}"><img src="data:image/png;base64,{data}"'
            f' alt="{_e(f.name)}" width="{w}" height="{h}">'
            f"<figcaption>{_e(f.caption)} (figures/{_e(f.name)}.png)</figcaption></figure>")


def _operability_table(result: StudyResult) -> str:
    headings = [_hkey(h) for h in result.headings_deg]
    header = ["controller", "all headings [%]", *[f"{h:.4g}° [%]" for h in headings]]
    rows = [[c, result.operability_pct.get(c, math.nan), *[_pct(result, c, h) for h in headings]]
            for c in result.controllers]
    if len(rows) > 1:
        mean = np.nanmean(np.array([r[1:] for r in rows], dtype=float), axis=0)
        rows.append(["overall (mean of controllers)", *mean.tolist()])
    text = []
    for c in result.controllers:
        pct = [(p, h) for h in headings if not math.isnan(p := _pct(result, c, h))]
        if pct:
            p, h = min(pct)
            text.append(f"{_e(c)}: worst heading {h:.4g}° ({p:.1f} %)")
    worst = f'<p class="note">{"; ".join(text)}.</p>' if text else ""
    return _table(header, rows) + worst


def _comparison_html(result: StudyResult) -> str:
    both = [c for c in result.cells if c.spectral_ok is not None and c.time_ok is not None]
    differ = sum(c.spectral_ok != c.time_ok for c in both)
    parts = [f'<p>{sum(c.source == "time" for c in result.cells)} of {len(result.cells)}'
             f" combinations judged by the time domain; {len(both)} judged by both methods,"
             f" whose verdicts differ in {differ}.</p>"]
    if not result.disagreements:
        parts.append('<p class="note">No disagreements between the methods were recorded.</p>')
        return "\n".join(parts)
    keys: list[str] = []
    for d in result.disagreements:
        keys += [k for k in d if k not in keys]
    shown = result.disagreements[:_MAX_TABLE_ROWS]
    parts.append(f"<h3>Disagreements ({len(result.disagreements)})</h3>")
    parts.append('<div class="scroll">'
                 + _table(keys, ([d.get(k) for k in keys] for d in shown), left=len(keys))
                 + "</div>")
    if len(shown) < len(result.disagreements):
        parts.append(f'<p class="note">{len(result.disagreements) - len(shown)} more not'
                     " shown.</p>")
    return "\n".join(parts)


def _html(result: StudyResult, figures: Sequence[_Figure]) -> str:
    s = result.summary()
    by = {f.name: _figure_html(f) for f in figures}
    missing = '<p class="note">{}</p>'.format
    sc = result.scatter
    meta = [("heavecomp version", result.version or "—"),
            ("study id", getattr(result, "study_id", "") or "—"), ("method", result.method),
            ("mode", result.mode), ("controllers", ", ".join(result.controllers)),
            ("headings", f"{len(result.headings_deg)}: "
             + ", ".join(f"{h:.4g}°" for h in result.headings_deg)),
            ("seeds", result.seeds), ("run length", f"{result.duration:g} s"),
            ("cells / combinations", f"{s['cells']} / {s['combinations']}"),
            ("time-domain runs", result.runs),
            ("reused runs (found on disk)", result.reused_runs),
            ("wall time", f"{result.wall_s:.3g} s"),
            ("scatter diagram", getattr(sc, "name", "") or "—")]
    criteria = result.criteria
    crit_text = criteria.to_toml() if hasattr(criteria, "to_toml") else str(criteria)
    src = getattr(criteria, "source", "") or "defaults"
    notes = getattr(sc, "notes", ()) or ()
    body = [
        "<h1>Operability study</h1>",
        f'<p class="note">heavecomp {_e(result.version)} · method {_e(result.method)} ·'
        f" {_e(result.mode)} mode</p>",
        '<table class="meta">' + "".join(f"<tr><th class=l>{_e(k)}</th><td>{_e(_fmt(v))}</td>"
                                         "</tr>" for k, v in meta) + "</table>",
        '<nav><a href="#operability">operability</a><a href="#maps">maps</a>'
        '<a href="#limiting">limiting criteria</a><a href="#comparison">spectral vs time</a>'
        '<a href="#series">time series</a><a href="#inputs">rig and criteria</a></nav>',
        '<section id="operability"><h2>Operability [%]</h2>',
        "<p>The probability-weighted share of the scatter diagram that is operable, per"
        " controller, per heading and over all headings (weighted equally).</p>",
        _operability_table(result), by.get("operability_polar", ""), "</section>",
        '<section id="maps"><h2>Operability map (Hs x period)</h2>',
        by.get("operability_map", missing("No cells were judged.")), "</section>",
        '<section id="limiting"><h2>Limiting criterion</h2>',
        by.get("limiting_map", missing("No cells were judged.")), "</section>",
        '<section id="comparison"><h2>Spectral vs time domain</h2>',
        by.get("spectral_vs_time", missing(
            f"No cell was run by both methods (method {_e(result.method)}).")),
        _comparison_html(result), "</section>",
        '<section id="series"><h2>Residual time series</h2>',
        by.get("residual_series", missing("No time series were kept.")), "</section>",
        '<section id="inputs"><h2>Rig, criteria and scatter diagram</h2>',
        f"<h3>Rig ({_e(result.rig.get('source', '—'))})</h3>",
        f"<pre>{_e(_toml_like(result.rig))}</pre>",
        f"<h3>Criteria ({_e(src)})</h3><pre>{_e(crit_text)}</pre>",
        f"<h3>Scatter diagram</h3><p>{_e(getattr(sc, 'name', ''))}"
        f" ({len(sc.hs)} Hs x {len(sc.period)} period bins): {_e(getattr(sc, 'source', ''))}"
        "</p>",
        f"<p><b>Periods:</b> {_e(result.period_note)}</p>",
        "".join(f'<p class="note">{_e(n)}</p>' for n in notes), "</section>",
        f'<footer><p class="note">Written by heavecomp {_e(result.version)}.</p></footer>',
    ]
    head = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f'<meta name="generator" content="heavecomp {_e(result.version)}">'
        f'<meta name="heavecomp-figures" content="{len(figures)}">'
        f"<title>Operability study · heavecomp {_e(result.version)}</title>"
        f"<style>{_CSS}</style></head>"
    )
    return (f'{head}\n<body data-figures="{len(figures)}">\n' + "\n".join(body)
            + f"\n<script>{_SCRIPT}</script>\n</body></html>\n")
