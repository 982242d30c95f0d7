"""The crane-tip motion a run needs (:mod:`heavecomp.motion`) and the Wiener preview.

The motion itself (truth, MRU measurement, the oracle's preview) is physics and lives in
:mod:`heavecomp.motion`, re-exported here; what the simulation adds is
:func:`wiener_preview`, the optimal forecasts of the ``wiener`` bound.
"""

from __future__ import annotations

import numpy as np

from heavecomp.caches import CACHES
from heavecomp.motion import (  # noqa: F401  (re-exported)
    N_COMPONENTS,
    TipMotion,
    _vessel_or_default,
    sea_transfer,
    streams,
    synthesize_tip_motion,
    tip_components,
    tip_motion,
    tip_motion_chunks,
    tip_spectrum,
)
from heavecomp.sea import SeaState
from heavecomp.vessel import CraneVessel

__all__ = [
    "TipMotion", "tip_motion", "synthesize_tip_motion", "tip_motion_chunks", "tip_components",
    "streams", "tip_spectrum", "wiener_preview", "sea_transfer",
]


def wiener_preview(
    sea: SeaState, vessel: CraneVessel | None, motion: TipMotion, noise_std: float,
    instrument=None,
) -> TipMotion:
    """``motion`` with its preview replaced by the optimal linear (Wiener) forecasts.

    The forecasts of z and dz/dt at t_k + preview from the MRU samples up to t_k
    (40 s of memory; with an MRU latency they measure up to t_k - latency, so the
    forecast reaches preview + latency ahead of them), by
    :class:`heavecomp.predict.wiener.WienerPredictor` on the true crane-tip spectrum:
    the `wiener` controller's reference (not a bound: see
    :attr:`heavecomp.metrics.RunMetrics.information_limit`). ``instrument``: the
    inertial MRU whose heave ``motion.z_meas`` is, forecast through its filter and error
    spectrum (its latency is part of the filter), as the information limit does.
    """
    from dataclasses import replace

    horizon = motion.preview + (0.0 if instrument is not None else motion.latency)
    pz, pv = _wiener(sea, vessel, motion.dt, noise_std, horizon,
                     instrument).apply(motion.z_meas)
    for a in (pz, pv):
        a.flags.writeable = False
    return replace(motion, preview_z=pz, preview_vz=pv)


def _wiener(sea: SeaState, vessel: CraneVessel | None, dt: float, noise_std: float,
            horizon: float, instrument=None):
    """The Wiener predictor's weights for this sea, vessel and horizon (cached).

    Remembered in the ``"wiener_predictor"`` cache (:mod:`heavecomp.caches`) with
    ``vessel`` resolved first, as :func:`tip_motion` does. ``instrument``: an
    :class:`heavecomp.mru.InertialMRU` whose heave output the forecast reads (its
    filter, latency and error spectrum in closed form; ``noise_std`` unused), or None
    (the true motion plus white noise of ``noise_std``).
    """
    return _wiener_predictor(sea, _vessel_or_default(vessel), dt, noise_std, horizon,
                             instrument)


def _build_wiener(sea: SeaState, vessel: CraneVessel, dt: float, noise_std: float,
                  horizon: float, instrument=None):
    """:func:`_wiener` without the cache."""
    from heavecomp.predict.wiener import WienerPredictor

    omega = np.linspace(0.01, 6.0, 6000)
    s = tip_spectrum(sea, vessel, omega)
    if instrument is None:
        return WienerPredictor.from_spectrum(omega, s, dt, noise_std, horizon)
    from heavecomp.mru import heave_error_psd, heave_transfer

    # the sensor error (noise and bias through the heave filter) lies near the corner
    # wc, far below the waves: on its own log grid from 1e-4 wc to the Nyquist frequency
    g = np.geomspace(1e-4 * instrument.wc, np.pi / dt, 4000)
    noise = heave_error_psd(instrument, g, np.zeros_like(g))[1]
    # 40 s of memory as the white case. A longer past would separate the slow error
    # from the waves a little better in theory (S4, 5cm-5pct: forecast error RMS 1.42 mm
    # at 40 s, 1.26 at 120 s), but the weights are ill-conditioned (largest ~150), and
    # at 120 s the first forecasts of the metric window reach back before the record:
    # measured, that memory gave 3-14 cm instead of 1.3 mm (40 s: 1.25-1.37 mm, seeds 0-3)
    return WienerPredictor.from_measurement(omega, s, dt, horizon,
                                            heave_transfer(instrument, omega), g, noise)


_wiener_predictor = CACHES.add("wiener_predictor", _build_wiener, maxsize=64)
