"""The paper's experiments on AHC-Bench: Tables 1-2 and the Fig. 4 prediction case."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from heavecomp._validation import HeavecompInputError, require_finite_array, require_positive
from heavecomp.controllers import CONTROLLERS, names
from heavecomp.predict import fit_selected
from heavecomp.scenarios import AHC_BENCH, MODES, BenchCase, bench_scenario
from heavecomp.sea import SeaState
from heavecomp.simulation import simulate
from heavecomp.simulation.batch import BenchRow, run_bench  # noqa: F401  (re-exported)
from heavecomp.system import System

__all__ = [
    "BenchRow",
    "run_bench",
    "summarise",
    "PredictionCase",
    "prediction_case",
    "predict_series",
    "FIG4_CASES",
]

#: The three "typical" sea states of our Fig. 4 reproduction (case label, seed).
FIG4_CASES = (("S2", 0), ("S4", 0), ("S6", 0))


def summarise(rows: list[BenchRow]) -> list[dict[str, object]]:
    """Mean and worst over seeds for each (mode, case, controller), as plain records.

    Accuracies in percent: ``mean_pct``, ``worst_pct``, ``paper_pct`` (the paper's
    Table 1 for speed mode, Table 2 for displacement mode; only the paper's
    scheme ``pid-smith-ar`` has a paper value, the others repeat it for reference).
    """
    out: list[dict[str, object]] = []
    keys = sorted(
        {(r.mode, r.case.case, r.controller) for r in rows},
        key=lambda k: (MODES.index(k[0]), k[1], COMPARE_CONTROLLERS.index(k[2])
                       if k[2] in COMPARE_CONTROLLERS else 99),
    )
    for mode, case_name, ctrl in keys:
        sel = [r for r in rows if (r.mode, r.case.case, r.controller) == (mode, case_name, ctrl)]
        case = sel[0].case
        acc = np.array([r.result.metrics.accuracy for r in sel]) * 100.0
        met = [r.result.metrics for r in sel]
        out.append(
            {
                "mode": mode,
                "case": case_name,
                "hs_m": case.hs,
                "tp_s": case.tp,
                "controller": ctrl,
                "seeds": len(sel),
                "mean_pct": float(acc.mean()),
                "worst_pct": float(acc.min()),
                "paper_pct": 100.0 * (case.paper_hc if mode == "speed" else case.paper_pc),
                "information_limit_pct": float(np.mean([m.information_limit for m in met]) * 100),
                "rms_efficiency_pct": float(np.mean([m.rms_efficiency for m in met]) * 100),
                "peak_residual_m": float(np.max([m.peak_residual for m in met])),
                "residual_significant_m": float(np.mean([m.residual_significant for m in met])),
                "residual_max_height_m": float(np.max([m.residual_max_height for m in met])),
                "tip_significant_m": float(np.mean([m.tip_significant for m in met])),
                "residual_drift_m": float(np.max([m.residual_drift for m in met])),
                "max_stroke_m": float(np.max([m.max_stroke for m in met])),
                "max_speed_m_per_min": float(np.max([m.max_speed for m in met]) * 60.0),
                "max_pressure_bar": float(np.max([m.max_pressure for m in met]) / 1e5),
                **{f"{k}_fraction": float(np.mean([getattr(m, f"{k}_fraction") for m in met]))
                   for k in ("relief", "end_stop", "spool_saturation", "speed_limit",
                             "stroke_guard", "limit")},
                "ar_order": float(np.mean([r.result.ar_order for r in sel])),
            }
        )
    return out


@dataclass(frozen=True)
class PredictionCase:
    """The Fig. 4 experiment: train an AR model, forecast, measure the error.

    Attributes
    ----------
    label : str
        Case label.
    dt : float
        AR sample period [s].
    train : np.ndarray
        Training samples (measured) [m].
    truth : np.ndarray
        True motion over the forecast window [m].
    forecast : np.ndarray
        AR forecast over the forecast window [m].
    order : int
        AR order chosen by AIC (eq. 26-27).
    coefficients : np.ndarray
        a_1..a_p (eq. 23).
    error : float
        sum |forecast - truth| / sum |truth| over the window, a fraction.
    """

    label: str
    dt: float
    train: np.ndarray
    truth: np.ndarray
    forecast: np.ndarray
    order: int
    coefficients: np.ndarray
    error: float


def predict_series(
    measured: np.ndarray,
    truth: np.ndarray,
    dt: float,
    train: float,
    horizon: float,
    max_order: int = 40,
    label: str = "",
) -> PredictionCase:
    """Fit on the first ``train`` seconds of ``measured``, forecast ``horizon`` seconds.

    Parameters
    ----------
    measured : np.ndarray
        Measured series at period ``dt`` [m].
    truth : np.ndarray
        What the forecast is scored against, same sampling [m] (the measured series
        itself for real records).
    dt : float
        Sample period [s].
    train, horizon : float
        Training length and forecast length [s].
    max_order : int
        Largest AR order for AIC.
    label : str
        Case label.
    """
    measured = require_finite_array("heave", measured)
    require_positive("train [s]", train)
    require_positive("horizon [s]", horizon)
    n_train = int(round(train / dt))
    n_fc = int(round(horizon / dt))
    if n_train + n_fc > len(measured):
        raise HeavecompInputError(
            f"the record has {len(measured) * dt:.1f} s, fewer than train + horizon ="
            f" {train + horizon:.1f} s; shorten --train or --horizon"
        )
    x = measured[:n_train]
    if n_train < 4:
        raise HeavecompInputError(f"train [s] gives only {n_train} samples; need at least 4")
    model = fit_selected(x, max_order)
    p = model.order
    fc = model.forecast(n_fc)
    tr = np.asarray(truth[n_train : n_train + n_fc], dtype=float)
    err = float(np.sum(np.abs(fc - tr)) / np.sum(np.abs(tr)))
    return PredictionCase(label, dt, x, tr, fc, p, model.coefficients, err)


def prediction_case(
    sea: SeaState,
    seed: int,
    train: float = 100.0,
    horizon: float = 15.0,
    decimation: int = 10,
    label: str = "",
    system: System | None = None,
) -> PredictionCase:
    """Fig. 4 on a synthetic sea: MRU at 100 Hz with AHC-Bench noise, block-averaged.

    ``system`` (:meth:`heavecomp.rig.Rig.system`) replaces AHC-Bench's vessel, MRU
    noise and period.

    The AR runs on the same 10 Hz block means the in-loop predictor uses
    (:class:`heavecomp.control.reference.ARHeavePredictor`); the forecast is
    scored against the true crane-tip motion at the block centres.
    """
    from heavecomp.motion import tip_motion

    system = AHC_BENCH.system if system is None else system
    dt = system.dt
    n = int(round((train + horizon) / dt)) + decimation
    m = tip_motion(sea, seed, dt, n, system.mru.noise_std, 0.0, system.vessel)
    k = (n // decimation) * decimation
    meas = m.z_meas[:k].reshape(-1, decimation).mean(axis=1)
    # truth at the block centres, (decimation - 1)/2 samples into each block
    t_c = (np.arange(len(meas)) * decimation + 0.5 * (decimation - 1)) * dt
    truth = np.interp(t_c, np.arange(n) * dt, m.z)
    return predict_series(meas, truth, dt * decimation, train, horizon, label=label)


#: Every controller `compare` shows, weakest to strongest: the whole registry.
COMPARE_CONTROLLERS = tuple(CONTROLLERS)
#: Dead times of the delay sweep [s].
SWEEP_DELAYS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5)


def delay_sweep(
    delays: Iterable[float] = SWEEP_DELAYS,
    controllers: Iterable[str] = COMPARE_CONTROLLERS,
    case: BenchCase = AHC_BENCH.cases[3],
    mode: str = "displacement",
    seeds: Iterable[int] = AHC_BENCH.seeds,
    progress: Callable[[int, int, str], None] | None = None,
    system: System | None = None,
) -> list[dict[str, object]]:
    """Accuracy of each controller against the loop dead time tau (mean over seeds).

    Each controller is re-tuned for each tau (the section-4.2 procedure is run on
    the loop it closes), as a commissioning engineer would.
    """
    jobs = [(d, c, s) for d in delays for c in controllers for s in seeds]
    acc: dict[tuple[float, str], list[float]] = {}
    for i, (d, c, s) in enumerate(jobs):
        system_d = (AHC_BENCH.system if system is None else system).with_(delay=float(d))
        res = simulate(bench_scenario(case, mode, s, system=system_d), c)
        acc.setdefault((float(d), c), []).append(res.metrics.accuracy)
        if progress is not None:
            progress(i + 1, len(jobs), f"tau={d:g} s {c} seed {s}")
    return [
        {"delay_s": d, "controller": c, "case": case.case, "hs_m": case.hs, "tp_s": case.tp,
         "mode": mode, "mean_pct": 100 * float(np.mean(v)), "worst_pct": 100 * float(np.min(v))}
        for (d, c), v in acc.items()
    ]


def robustness(
    controllers: Iterable[str] = names("study"),
    spread: float = 0.3,
    cases: Iterable[BenchCase] = AHC_BENCH.cases,
    mode: str = "displacement",
    seeds: Iterable[int] = (0,),
    progress: Callable[[int, int, str], None] | None = None,
    system: System | None = None,
) -> list[dict[str, object]]:
    """How the controllers degrade when their internal model is wrong, or the MRU noisier.

    The true plant stays nominal; the controller's Smith model (and the horizon of
    its prediction, which is the model's dead time) is wrong by ``spread`` one way
    at a time (:func:`heavecomp.control.margins.model_errors`), or the MRU noise is
    doubled. Each row also carries the linearised loop's stability
    (:func:`heavecomp.control.margins.loop_margins`).
    """
    from heavecomp.control.build import build_controller
    from heavecomp.control.margins import loop_margins, model_errors

    system = AHC_BENCH.system if system is None else system
    nominal = system.drive()  # no sea needed for the models
    variants: list[tuple[str, object, float]] = [("nominal", None, 1.0)]
    variants += [(k, m, 1.0) for k, m in model_errors(nominal, spread).items()]
    variants.append(("noise x2", None, 2.0))
    cases = list(cases)
    seeds = list(seeds)
    jobs = [(v, c, k, s) for v in variants for c in controllers for k in cases for s in seeds]
    rows: list[dict[str, object]] = []
    margins_cache: dict[tuple[str, str], object] = {}
    for i, ((name, model, noise_factor), ctrl, case, seed) in enumerate(jobs):
        noisy = system.with_(noise_std=system.mru.noise_std * noise_factor)
        sc = bench_scenario(case, mode, seed, system=noisy)
        res = simulate(sc, ctrl, model=model)
        key = (name, ctrl)
        if key not in margins_cache:
            c = build_controller(system, ctrl, mode, model=model)
            margins_cache[key] = loop_margins(nominal, c.gains, sc.speed_mode, c.model,
                                              smith=c.config.smith)
        mg = margins_cache[key]
        rows.append({
            "variant": name, "controller": ctrl, "case": case.case, "hs_m": case.hs,
            "seed": seed, "mode": mode, "accuracy_pct": 100 * res.metrics.accuracy,
            "limit_fraction": res.metrics.limit_fraction,
            "spectral_radius": mg.spectral_radius, "stable": bool(mg.stable),
            "gain_margin_up": mg.gain_up, "delay_margin_s": mg.delay_margin,
        })
        if progress is not None:
            progress(i + 1, len(jobs), f"{name} {ctrl} {case.case}")
    return rows


def tuning_records(system: System | None = None) -> list[dict[str, object]]:
    """The section-4.2 tuning of each loop (both modes, with and without the Smith
    predictor) for AHC-Bench's drive, or a system's, with the log."""
    from heavecomp.control.build import tuned

    system = AHC_BENCH.system if system is None else system
    recs = []
    for mode in MODES:
        for smith in (False, True):
            r = tuned(system.winch, system.delay, system.dt, mode == "speed", smith)
            g = r.gains
            recs.append({
                "mode": mode, "loop": "inside the Smith predictor" if smith else "plain PID",
                "kp": g.kp, "ti_s": g.ti if np.isfinite(g.ti) else None, "td_s": g.td,
                "decay_ratio": r.decay_ratio, "overshoot": r.overshoot, "log": list(r.log),
            })
    return recs


def noise_diagnosis(system: System | None = None,
                    controller: str = "pid-smith-ar") -> list[dict[str, object]]:
    """What limits the paper's scheme: each sea state (seed 0) with and without MRU noise.

    One record per case: ``{mode}_noisy_pct`` and ``{mode}_noise_free_pct``.
    """
    system = AHC_BENCH.system if system is None else system
    noise = system.mru.noise_std
    recs = []
    for case in AHC_BENCH.cases:
        rec: dict[str, object] = {"case": case.case, "hs_m": case.hs, "tp_s": case.tp}
        for mode in ("speed", "displacement"):
            for label, std in (("noisy", noise), ("noise_free", 0.0)):
                res = simulate(bench_scenario(case, mode, 0, system=system.with_(noise_std=std)),
                               controller)
                rec[f"{mode}_{label}_pct"] = 100 * res.metrics.accuracy
        recs.append(rec)
    return recs


#: The paper's compensation figures: (mode, case, figure number).
PAPER_FIGURES = (
    ("speed", "S1", 6), ("speed", "S2", 7), ("speed", "S3", 8), ("speed", "S4", 9),
    ("displacement", "S2", 11), ("displacement", "S3", 12), ("displacement", "S4", 13),
    ("displacement", "S6", 14),
)


@dataclass(frozen=True)
class FigureData:
    """What the paper's figures show, computed: Fig. 4's forecasts and, per figure of
    :data:`PAPER_FIGURES`, 60 s of reference and output (t [s], reference, output)."""

    prediction_cases: list[PredictionCase]
    compensation: list[dict[str, object]]


def paper_figures(system: System | None = None,
                  controller: str = "pid-smith-ar") -> FigureData:
    """The runs behind the paper's Fig. 4 and Figs. 6-9, 11-14 (seed 0, 200-260 s)."""
    system = AHC_BENCH.system if system is None else system
    by_name = {c.case: c for c in AHC_BENCH.cases}
    cases = []
    for name, seed in FIG4_CASES:
        c = by_name[name]
        sea = bench_scenario(c, "displacement", seed).sea
        cases.append(prediction_case(
            sea, seed, label=f"Case {'ABC'[len(cases)]}: {name} Hs={c.hs:g} m Tp={c.tp:g} s",
            system=system))
    comp = []
    for mode, name, num in PAPER_FIGURES:
        c = by_name[name]
        sc = bench_scenario(c, mode, 0, system=system)
        res = simulate(sc, controller, keep_traces=True)
        tr, motion = res.traces, res.motion
        k = slice(int(200 / sc.system.dt), int(260 / sc.system.dt))
        speed = mode == "speed"
        comp.append({
            "mode": mode, "case": name, "number": num, "hs_m": c.hs, "tp_s": c.tp,
            "controller": controller, "accuracy_pct": 100 * res.metrics.accuracy,
            "t": np.arange(len(tr.y))[k] * sc.system.dt,
            "reference": (motion.vz if speed else motion.z)[k],
            "output": (tr.v if speed else tr.y)[k],
        })
    return FigureData(cases, comp)

