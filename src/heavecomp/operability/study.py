"""An operability study: which cells of a scatter diagram a rig and controller can work in.

A study crosses the cells of a :class:`~heavecomp.operability.scatter.ScatterDiagram`
(Hs, Tp, probability) with headings and controllers, judges every combination by the
:class:`~heavecomp.operability.criteria.Criteria`, and weights the operable ones by
their probability. Two methods give the figures of a combination:

- ``spectral`` (:mod:`heavecomp.operability.spectral`): the linearised loop on the
  cell's spectrum, microseconds a cell;
- ``time``: full simulations on the nonlinear plant (:func:`heavecomp.simulation.simulate`),
  one per seed, the verdict by the criteria's seeds rule.

``both`` screens every combination spectrally and then simulates the ones whose
spectral verdict is close to a criterion's limit (a margin within ``boundary`` of
1) and a random sample of the rest (``sample`` of them, seeded), and reports where
the two methods disagree.

Every figure is a flat row (:data:`ROW_FIELDS`), the unit of the Parquet dataset a
campaign writes; a run's identity (:func:`run_id`) is a hash of everything that
determines its result, so that a resumed campaign finds it on disk.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = ["RunTask", "ROW_FIELDS", "run_id", "StudyResult", "CellVerdict", "run_batch",
           "DEFAULT_HEADINGS", "FIGURES"]

#: the twelve headings of a default study [deg] (0 following seas, 180 head seas)
DEFAULT_HEADINGS = tuple(float(h) for h in range(0, 360, 30))

#: the figures a criterion may read (heavecomp.operability.criteria ROW_KEYS) + accuracy
FIGURES = ("residual_hs_m", "peak_residual_m", "end_stop_fraction", "relief_fraction",
           "max_speed_fraction", "max_stroke_m", "accuracy")

#: a row of the dataset: identity (the run's and its study's,
#: :mod:`heavecomp.operability.identity`), cell, then the figures (SI; accuracy as a
#: fraction)
ROW_FIELDS = ("run_id", "study_id", "method", "controller", "mode", "heading_deg", "hs_m",
              "tp_s",
              "i_hs", "j_period", "probability", "seed", "duration_s", *FIGURES, "wall_s")


@dataclass(frozen=True)
class RunTask:
    """One time-domain run of a study (picklable, hashable: a campaign's unit of work).

    Attributes
    ----------
    controller : str
        Controller name (:data:`heavecomp.controllers.CONTROLLERS`).
    mode : str
        "displacement" or "speed".
    heading_deg : float
        Wave heading [deg].
    hs, tp : float
        Significant wave height [m] and peak period [s] of the cell.
    i_hs, j_period : int
        The cell's indices in the scatter diagram.
    probability : float
        The cell's probability [-].
    seed : int
        Seed of the sea and the MRU noise.
    duration : float
        Simulated time [s] (training and fade-in included).
    rig : str
        The rig file's TOML text ("" for the built-in rig): part of the identity.
    study : str
        The study id of the study the run belongs to (written in its row; not part of
        the run's identity: the same run gives the same figures in any study).
    """

    controller: str
    mode: str
    heading_deg: float
    hs: float
    tp: float
    i_hs: int
    j_period: int
    probability: float
    seed: int
    duration: float
    rig: str = ""
    study: str = ""

    @property
    def run_id(self) -> str:
        """A stable identity of this run (:func:`run_id`)."""
        return run_id(self)


def run_id(task: RunTask) -> str:
    """A 16-hex-digit hash of everything that determines ``task``'s result."""
    key = json.dumps([task.controller, task.mode, round(task.heading_deg, 9),
                      round(task.hs, 9), round(task.tp, 9), task.seed,
                      round(task.duration, 9), task.rig], separators=(",", ":"))
    return hashlib.sha256(key.encode()).hexdigest()[:16]


def run_batch(tasks: Sequence[RunTask]) -> list[dict[str, Any]]:
    """Simulate ``tasks`` (time domain) and return one :data:`ROW_FIELDS` row each.

    A top-level function of plain data, so that a Dask worker (or any process) can
    run it; each task carries its seed, so the rows do not depend on where or in
    which order they run.
    """
    import time

    from heavecomp._threads import one_blas_thread
    from heavecomp.operability.criteria import row_from_metrics

    rows = []
    with one_blas_thread():
        for task in tasks:
            t0 = time.perf_counter()
            sc = _scenario(task)
            from heavecomp.simulation import simulate

            res = simulate(sc, task.controller)
            fig = row_from_metrics(res.metrics, sc.system.winch.spec.max_speed)
            fig["accuracy"] = float(res.metrics.accuracy)
            rows.append(_row(task, "time", task.seed, fig, time.perf_counter() - t0))
    return rows


def _row(task: RunTask, method: str, seed: int, fig: Mapping[str, float], wall: float
         ) -> dict[str, Any]:
    out: dict[str, Any] = {
        "run_id": task.run_id if method == "time" else f"s-{task.run_id}",
        "study_id": task.study, "method": method, "controller": task.controller,
        "mode": task.mode,
        "heading_deg": float(task.heading_deg), "hs_m": float(task.hs), "tp_s": float(task.tp),
        "i_hs": int(task.i_hs), "j_period": int(task.j_period),
        "probability": float(task.probability), "seed": int(seed),
        "duration_s": float(task.duration),
    }
    for k in FIGURES:
        out[k] = float(fig[k])
    out["wall_s"] = float(wall)
    return out


def _scenario(task: RunTask):
    """The :class:`heavecomp.scenarios.Scenario` of ``task`` (its rig parsed anew)."""
    from heavecomp.rig import Rig, parse_rig
    from heavecomp.scenarios import AHC_BENCH, Scenario
    from heavecomp.sea import SeaState

    if task.rig:
        import tomllib

        rig = parse_rig(tomllib.loads(task.rig))
    else:
        rig = Rig.default()
    sea = SeaState(hs=task.hs, tp=task.tp, heading=math.radians(task.heading_deg))
    return Scenario(sea=sea, mode=task.mode, seed=task.seed, system=rig.system(),
                    t_end=task.duration, t_on=AHC_BENCH.t_on,
                    t_metric=min(AHC_BENCH.t_metric, task.duration - 60.0))


@dataclass(frozen=True)
class CellVerdict:
    """The verdict on one (controller, heading, cell).

    Attributes
    ----------
    controller : str
    heading_deg : float
    i_hs, j_period : int
        The cell.
    hs, tp, probability : float
        Its Hs [m], Tp [s] and probability [-].
    operable : bool
        The study's verdict (the time domain's where it ran, else the spectral one).
    limiting : str or None
        The criterion with the worst margin (None: every one holds).
    source : str
        "spectral" or "time": where the verdict comes from.
    spectral_ok, time_ok : bool or None
        Each method's verdict (None: not run).
    margin : float
        The worst value/limit ratio of the verdict's source (< 1: operable).
    """

    controller: str
    heading_deg: float
    i_hs: int
    j_period: int
    hs: float
    tp: float
    probability: float
    operable: bool
    limiting: str | None
    source: str
    spectral_ok: bool | None
    time_ok: bool | None
    margin: float


@dataclass
class StudyResult:
    """Everything a study found, for the summary, the report and the tests.

    Attributes
    ----------
    controllers : tuple of str
    headings_deg : tuple of float
    mode : str
    method : str
        "spectral", "time" or "both".
    seeds : int
    duration : float
        Simulated time of a time-domain run [s].
    scatter : ScatterDiagram
        The diagram (in Tp).
    criteria : Criteria
    rig : dict
        :meth:`heavecomp.rig.Rig.summary`.
    period_note : str
        How the diagram's periods were converted (Tz -> Tp), or that they were Tp.
    spectral : list of dict
        One :data:`ROW_FIELDS` row per (controller, heading, cell) screened.
    time : list of dict
        One row per time-domain run.
    cells : list of CellVerdict
    operability_pct : dict
        Per controller: the probability-weighted operable share of the diagram [%],
        over all headings equally.
    per_heading_pct : dict
        Per controller: {heading_deg: operability [%]}.
    disagreements : list of dict
        Where the two methods' verdicts or figures differ (cell, figure, both values).
    series : list of dict
        A few residual time series for the report: controller, heading_deg, hs, tp,
        t (s) and residual (m) arrays.
    runs, reused_runs : int
        Time-domain runs in the study, and how many of them a resumed campaign found
        on disk.
    wall_s : float
        The study's wall time [s].
    version : str
        heavecomp's version.
    study_id : str
        The study id (:mod:`heavecomp.operability.identity`; "" if none was made).
    """

    controllers: tuple[str, ...]
    headings_deg: tuple[float, ...]
    mode: str
    method: str
    seeds: int
    duration: float
    scatter: Any
    criteria: Any
    rig: dict[str, Any]
    period_note: str
    spectral: list[dict[str, Any]] = field(default_factory=list)
    time: list[dict[str, Any]] = field(default_factory=list)
    cells: list[CellVerdict] = field(default_factory=list)
    operability_pct: dict[str, float] = field(default_factory=dict)
    per_heading_pct: dict[str, dict[float, float]] = field(default_factory=dict)
    disagreements: list[dict[str, Any]] = field(default_factory=list)
    series: list[dict[str, Any]] = field(default_factory=list)
    runs: int = 0
    reused_runs: int = 0
    wall_s: float = 0.0
    version: str = ""
    study_id: str = ""

    def comparison(self) -> dict[str, Any]:
        """How the two methods compare where both ran: verdicts agreeing, and the ratio
        spectral / time of each figure (median and 10-90 % range over combinations)."""
        import numpy as np

        both = [c for c in self.cells if c.spectral_ok is not None and c.time_ok is not None]
        out: dict[str, Any] = {"verified": len(both),
                               "verdicts_agree": sum(c.spectral_ok == c.time_ok for c in both)}
        out["agree_pct"] = (100.0 * out["verdicts_agree"] / len(both)) if both else None
        spec = {(r["controller"], float(r["heading_deg"]), int(r["i_hs"]), int(r["j_period"])): r
                for r in self.spectral}
        groups: dict[tuple, list] = {}
        for r in self.time:
            key = (r["controller"], float(r["heading_deg"]), int(r["i_hs"]), int(r["j_period"]))
            groups.setdefault(key, []).append(r)
        for fig in ("residual_hs_m", "peak_residual_m", "max_stroke_m", "accuracy"):
            ratios = [spec[k][fig] / np.mean([r[fig] for r in rows])
                      for k, rows in groups.items()
                      if k in spec and np.mean([r[fig] for r in rows]) > 0]
            name = fig.removesuffix("_m")
            if ratios:
                p10, p50, p90 = np.percentile(ratios, [10, 50, 90])
                out[f"{name}_ratio_median"] = float(p50)
                out[f"{name}_ratio_p10"] = float(p10)
                out[f"{name}_ratio_p90"] = float(p90)
        return out

    def summary(self) -> dict[str, Any]:
        """The ``--json`` object: operability per controller and overall, counts, time."""
        overall = (sum(self.operability_pct.values()) / len(self.operability_pct)
                   if self.operability_pct else float("nan"))
        return {
            "operability_pct": {**self.operability_pct, "overall": overall},
            "per_heading_pct": {c: {f"{h:g}": v for h, v in d.items()}
                                for c, d in self.per_heading_pct.items()},
            "cells": len({(c.i_hs, c.j_period) for c in self.cells}),
            "combinations": len(self.cells),
            "runs": self.runs,
            "reused_runs": self.reused_runs,
            "wall_s": self.wall_s,
            "method": self.method,
            "mode": self.mode,
            "controllers": list(self.controllers),
            "headings_deg": list(self.headings_deg),
            "seeds": self.seeds,
            "disagreements": len(self.disagreements),
            "comparison": self.comparison(),
            "period_note": self.period_note,
            "heavecomp_version": self.version,
            "study_id": self.study_id,
        }


@dataclass(frozen=True)
class Study:
    """What a study crosses and how (see the module docstring).

    Attributes
    ----------
    scatter : ScatterDiagram
        The diagram, its periods Tp (:meth:`ScatterDiagram.to_tp`).
    controllers : tuple of str
    headings_deg : tuple of float
        Wave headings [deg], equally likely.
    mode : str
        "displacement" or "speed".
    seeds : int
        Time-domain seeds per combination (0, 1, ...).
    duration : float
        Simulated time of a run [s] (training 100 s and fade-in included; metrics from
        120 s to the end).
    criteria : Criteria
    method : str
        "spectral", "time" or "both".
    boundary : float
        ``both``: combinations whose spectral worst finite margin lies within this of 1
        (value / limit in [1 - boundary, 1 + boundary]; zero-limit criteria such as
        "no end stop" have none, the stroke's stands for it) are verified in the time
        domain.
    sample : float
        ``both``: the share of the remaining combinations verified too, drawn with
        ``sample_seed`` [-].
    sample_seed : int
    rig_toml : str
        The rig's TOML text ("" for the built-in rig).
    period_note : str
        How the diagram's periods were made Tp.
    study_id : str
        The study id written in every row
        (:func:`heavecomp.operability.identity.study_identity`; not part of it).
    """

    scatter: Any
    controllers: tuple[str, ...]
    headings_deg: tuple[float, ...]
    mode: str
    seeds: int
    duration: float
    criteria: Any
    method: str = "spectral"
    boundary: float = 0.25
    sample: float = 0.05
    sample_seed: int = 0
    rig_toml: str = ""
    period_note: str = ""
    study_id: str = ""

    def __post_init__(self) -> None:
        from heavecomp._validation import (
            HeavecompInputError,
            require_choice,
            require_range,
        )

        require_choice("--method", self.method, ("spectral", "time", "both"))
        require_choice("--mode", self.mode, ("displacement", "speed"))
        if not self.controllers:
            raise HeavecompInputError("--controllers: give at least one controller")
        if not self.headings_deg:
            raise HeavecompInputError("--headings: give at least one heading [deg]")
        if self.method != "spectral" and self.seeds < 1:
            raise HeavecompInputError(f"--seeds must be >= 1 for --method {self.method},"
                                      f" got {self.seeds}")
        require_range("--duration [s]", self.duration, 180.0, 1e5)
        require_range("boundary", self.boundary, 0.0, 10.0)
        require_range("sample", self.sample, 0.0, 1.0)

    def rig(self) -> Any:
        """The :class:`heavecomp.rig.Rig` of :attr:`rig_toml`."""
        from heavecomp.rig import Rig, parse_rig

        if not self.rig_toml:
            return Rig.default()
        import tomllib

        return parse_rig(tomllib.loads(self.rig_toml))

    def combinations(self) -> list[tuple[str, float, Any]]:
        """(controller, heading_deg, cell) for every cell with probability > 0."""
        cells = list(self.scatter.cells())
        return [(c, h, cell) for c in self.controllers for h in self.headings_deg
                for cell in cells]

    def tasks(self, combos: Sequence[tuple[str, float, Any]]) -> list[RunTask]:
        """The time-domain runs of ``combos``, one per seed."""
        return [RunTask(c, self.mode, float(h), cell.hs, cell.period, cell.i, cell.j,
                        cell.probability, seed, self.duration, self.rig_toml, self.study_id)
                for c, h, cell in combos for seed in range(self.seeds)]


def spectral_rows(study: Study) -> list[dict[str, Any]]:
    """Screen every combination of ``study`` spectrally: one row each (seed -1)."""
    import time

    from heavecomp.operability.spectral import screen, spectral_loop
    from heavecomp.scenarios import AHC_BENCH
    from heavecomp.sea import SeaState

    system = study.rig().system()
    window = study.duration - min(AHC_BENCH.t_metric, study.duration - 60.0)
    rows: list[dict[str, Any]] = []
    for controller in study.controllers:
        combos = [(c, h, cell) for c, h, cell in study.combinations() if c == controller]
        t0 = time.perf_counter()
        loop = spectral_loop(system, controller, study.mode)
        seas = [SeaState(hs=cell.hs, tp=cell.period, heading=math.radians(h))
                for _, h, cell in combos]
        fig = screen(loop, seas, system.vessel, duration=window)
        wall = (time.perf_counter() - t0) / max(len(combos), 1)
        for k, (c, h, cell) in enumerate(combos):
            task = RunTask(c, study.mode, float(h), cell.hs, cell.period, cell.i, cell.j,
                           cell.probability, -1, study.duration, study.rig_toml,
                           study.study_id)
            rows.append(_row(task, "spectral", -1, {f: fig[f][k] for f in FIGURES}, wall))
    return rows


def _key(row: Mapping[str, Any]) -> tuple[str, float, int, int]:
    return (row["controller"], float(row["heading_deg"]), int(row["i_hs"]),
            int(row["j_period"]))


def _worst(verdict: Any) -> float:
    return max(verdict.margins.values()) if verdict.margins else 0.0


def select_for_time(study: Study, spectral: Sequence[Mapping[str, Any]]
                    ) -> list[tuple[str, float, Any]]:
    """``both``: the combinations to verify in the time domain (boundary + sample)."""
    import numpy as np

    cells = {(cell.i, cell.j): cell for cell in study.scatter.cells()}
    near, rest = [], []
    for row in spectral:
        # the criteria with a zero limit (no end stop) have no finite margin: how near a
        # cell is to its boundary is read from the others (the stroke's, for the end stop)
        margins = study.criteria.evaluate(row).margins.values()
        margin = max((m for m in margins if math.isfinite(m)), default=0.0)
        combo = (row["controller"], float(row["heading_deg"]),
                 cells[(int(row["i_hs"]), int(row["j_period"]))])
        (near if abs(margin - 1.0) <= study.boundary else rest).append(combo)
    rng = np.random.default_rng(study.sample_seed)
    n = int(round(study.sample * len(rest)))
    pick = sorted(rng.choice(len(rest), size=n, replace=False).tolist()) if n else []
    return near + [rest[i] for i in pick]


def judge(study: Study, spectral: Sequence[Mapping[str, Any]],
          time_rows: Sequence[Mapping[str, Any]]) -> StudyResult:
    """The verdicts, operability and disagreements from the rows of both methods."""
    crit = study.criteria
    spec = {_key(r): r for r in spectral}
    by_combo: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in time_rows:
        by_combo.setdefault(_key(r), []).append(r)
    verdicts: list[CellVerdict] = []
    disagreements: list[dict[str, Any]] = []
    for c, h, cell in study.combinations():
        key = (c, float(h), cell.i, cell.j)
        s_v = crit.evaluate(spec[key]) if key in spec else None
        t_rows = by_combo.get(key)
        t_v = crit.evaluate_cell(t_rows) if t_rows else None
        v = t_v if t_v is not None else s_v
        verdicts.append(CellVerdict(
            c, float(h), cell.i, cell.j, cell.hs, cell.period, cell.probability,
            bool(v.ok), v.limiting, "time" if t_v is not None else "spectral",
            None if s_v is None else bool(s_v.ok), None if t_v is None else bool(t_v.ok),
            _worst(v)))
        if s_v is not None and t_v is not None:
            t_mean = {f: sum(r[f] for r in t_rows) / len(t_rows) for f in FIGURES}
            if s_v.ok != t_v.ok:
                disagreements.append({
                    "controller": c, "heading_deg": float(h), "hs_m": cell.hs,
                    "tp_s": cell.period, "what": "verdict",
                    "spectral": "operable" if s_v.ok else f"not ({s_v.limiting})",
                    "time": "operable" if t_v.ok else f"not ({t_v.limiting})",
                    "spectral_margin": _worst(s_v), "time_margin": _worst(t_v)})
            for f in ("residual_hs_m", "peak_residual_m", "max_stroke_m"):
                a, b = float(spec[key][f]), t_mean[f]
                if b > 0 and abs(a - b) > 0.25 * b:
                    disagreements.append({
                        "controller": c, "heading_deg": float(h), "hs_m": cell.hs,
                        "tp_s": cell.period, "what": f, "spectral": a, "time": b,
                        "spectral_margin": _worst(s_v), "time_margin": _worst(t_v)})
    op: dict[str, float] = {}
    per: dict[str, dict[float, float]] = {}
    for c in study.controllers:
        per[c] = {}
        for h in study.headings_deg:
            sel = [v for v in verdicts if v.controller == c and v.heading_deg == float(h)]
            total = sum(v.probability for v in sel)
            per[c][float(h)] = 100.0 * sum(v.probability for v in sel if v.operable) / total
        op[c] = sum(per[c].values()) / len(per[c])
    rig = study.rig()
    from heavecomp import __version__

    return StudyResult(
        controllers=tuple(study.controllers), headings_deg=tuple(study.headings_deg),
        mode=study.mode, method=study.method, seeds=study.seeds, duration=study.duration,
        scatter=study.scatter, criteria=study.criteria, rig=rig.summary(),
        period_note=study.period_note, spectral=list(spectral), time=list(time_rows),
        cells=verdicts, operability_pct=op, per_heading_pct=per,
        disagreements=disagreements, runs=len(time_rows), version=__version__,
        study_id=study.study_id)


def residual_series(study: Study, result: StudyResult, n: int = 3) -> list[dict[str, Any]]:
    """A few residual time series for the report: the operable combination with the
    largest margin used, the worst non-operable one, and a middle one (re-simulated)."""
    import numpy as np

    from heavecomp.simulation import simulate

    if not result.cells:
        return []
    ranked = sorted(result.cells, key=lambda v: v.margin)
    picks = {id(v): v for v in (ranked[len(ranked) // 2],
                                max((v for v in ranked if v.operable), key=lambda v: v.margin,
                                    default=ranked[0]),
                                ranked[-1])}
    out = []
    for v in list(picks.values())[:n]:
        task = RunTask(v.controller, study.mode, v.heading_deg, v.hs, v.tp, v.i_hs,
                       v.j_period, v.probability, 0, study.duration, study.rig_toml)
        sc = _scenario(task)
        res = simulate(sc, v.controller, keep_traces=True)
        tr, motion = res.traces, res.motion
        t = np.arange(tr.y.size) * sc.system.dt
        keep = t >= sc.t_metric
        residual = (motion.z - tr.y)[keep]
        step = max(1, residual.size // 4000)
        out.append({"controller": v.controller, "heading_deg": v.heading_deg, "hs": v.hs,
                    "tp": v.tp, "operable": v.operable, "t": t[keep][::step],
                    "residual": residual[::step]})
    return out
