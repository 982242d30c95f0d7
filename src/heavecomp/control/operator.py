"""Operator priority: the crane operator's hoisting speed never starves the compensation.

The hook's speed limit is shared: the winch pays out the compensation and the
operator's hoisting (or lowering) at once. An operator who asks for the full rated
speed leaves nothing to cancel the heave (at Hs 3 m and 62.5 m/min the run's
accuracy fell to -190 % with a limit active 99.6 % of the time). The rule:

    v_op <= max(OPERATOR_MIN_SHARE * v_limit, v_limit - v_comp),
    v_comp = COMPENSATION_SIGMAS * sigma(dz/dt),

where ``v_limit`` is the hook speed limit and ``sigma(dz/dt)`` the crane tip's RMS
vertical speed, estimated from the training window alone (the MRU samples before
compensation engages): the variance of the differences of 10-sample block means,
less the part of it the MRU's noise explains. Three sigmas cover 99.7 % of a
Gaussian sea's speeds; the operator always keeps at least a tenth of the speed
limit, so that a load can still be landed in a sea that needs all of it (at the
cost of compensation, which the run's figures then show).

The limit is decided once, at engagement, and holds for the run; a run reports
the fraction of periods in which it acted (``operator_limited_fraction``) and the
speed delivered.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["OPERATOR_MIN_SHARE", "COMPENSATION_SIGMAS", "compensation_speed",
           "operator_speed"]

#: The operator always keeps this share of the hook speed limit [-].
OPERATOR_MIN_SHARE = 0.1
#: The compensation's share of the speed limit, in RMS tip speeds [-].
COMPENSATION_SIGMAS = 3.0
_BLOCK = 10  # MRU samples per block mean (10 Hz at 100 Hz)


def compensation_speed(z_train: np.ndarray, dt: float, noise_std: float) -> float:
    """The speed the compensation needs [m/s]: 3 RMS tip speeds, from training samples.

    Parameters
    ----------
    z_train : np.ndarray
        MRU crane-tip displacements before engagement [m] (non-finite ones skipped).
    dt : float
        Their sample period [s].
    noise_std : float
        The MRU's noise standard deviation [m] (white): its share of the differences
        is removed.
    """
    z = np.asarray(z_train, dtype=float)
    nb = z.size // _BLOCK
    if nb < 3:
        return 0.0
    blocks = z[:nb * _BLOCK].reshape(nb, _BLOCK).mean(axis=1)
    d = np.diff(blocks)
    d = d[np.isfinite(d)]
    if d.size < 2:
        return 0.0
    step = _BLOCK * dt
    var = float(np.mean(d * d)) - 2.0 * noise_std**2 / _BLOCK
    return COMPENSATION_SIGMAS * math.sqrt(max(var, 0.0)) / step


def operator_speed(requested: float, v_limit: float, v_comp: float) -> tuple[float, bool]:
    """The operator's speed as delivered [m/s] and whether the limit cut it.

    ``requested`` is the operator's hoisting speed [m/s] (sign: direction),
    ``v_limit`` the hook speed limit [m/s], ``v_comp`` :func:`compensation_speed`.
    """
    cap = max(OPERATOR_MIN_SHARE * v_limit, v_limit - v_comp)
    if abs(requested) <= cap:
        return float(requested), False
    return math.copysign(cap, requested), True
