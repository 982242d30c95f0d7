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
    sea: SeaState, vessel: CraneVessel | None, motion: TipMotion, noise_std: float
) -> TipMotion:
    """``motion`` with its preview replaced by the optimal linear (Wiener) forecasts.

    The forecasts of z and dz/dt at t_k + preview from the MRU samples up to t_k
    (40 s of memory; with an MRU latency they measure up to t_k - latency, so the
    forecast reaches preview + latency ahead of them), by
    :class:`heavecomp.predict.wiener.WienerPredictor` on the true crane-tip spectrum:
    the `wiener` controller's reference (not a bound: see
    :attr:`heavecomp.metrics.RunMetrics.information_limit`).
    """
    from dataclasses import replace

    horizon = motion.preview + motion.latency
    pz, pv = _wiener(sea, vessel, motion.dt, noise_std, horizon).apply(motion.z_meas)
    for a in (pz, pv):
        a.flags.writeable = False
    return replace(motion, preview_z=pz, preview_vz=pv)


def _wiener(sea: SeaState, vessel: CraneVessel | None, dt: float, noise_std: float,
            horizon: float):
    """The Wiener predictor's weights for this sea, vessel and horizon (cached).

    Remembered in the ``"wiener_predictor"`` cache (:mod:`heavecomp.caches`) with
    ``vessel`` resolved first, as :func:`tip_motion` does.
    """
    return _wiener_predictor(sea, _vessel_or_default(vessel), dt, noise_std, horizon)


def _build_wiener(sea: SeaState, vessel: CraneVessel, dt: float, noise_std: float,
                  horizon: float):
    """:func:`_wiener` without the cache."""
    from heavecomp.predict.wiener import WienerPredictor

    omega = np.linspace(0.01, 6.0, 6000)
    return WienerPredictor.from_spectrum(
        omega, tip_spectrum(sea, vessel, omega), dt, noise_std, horizon
    )


_wiener_predictor = CACHES.add("wiener_predictor", _build_wiener, maxsize=64)
