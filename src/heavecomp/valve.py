"""The servo valve as it is: a critically centred 4-way orifice valve (Merritt).

The paper's eq. (1), Q_L = K_q x_v - K_c p_L, is a linearisation. The valve it
linearises meters the flow through two orifices in series (supply to one motor
port, the other port to tank); with turbulent orifice flow and a symmetric,
critically centred spool (Merritt, *Hydraulic Control Systems*, eq. 5-22):

    Q_L = C_d w x_v sqrt((p_s - sgn(x_v) p_L) / rho) - C_v p_L

per motor, with x_v the spool opening (|x_v| <= 1, the area gradient folded
into w), p_s the supply pressure and C_v the laminar leakage across the lands.
The flow gain and the flow-pressure coefficient at an operating point
(x_0, p_0) are the slopes (:func:`orifice_coefficients`):

    K_q = dQ_L/dx_v = C_d w sqrt((p_s - sgn(x_0) p_0) / rho)
    K_c = -dQ_L/dp_L = C_d w |x_0| / (2 sqrt(rho (p_s - sgn(x_0) p_0))) + C_v

K_c is zero at null and grows with the opening, and K_q differs between the two
directions when the motors carry a load; :class:`heavecomp.hydraulics.HydraulicWinch`
sizes the valve and its amplifier's direction gains from them.

Below ``dp_laminar`` (1 bar) of pressure drop the square root is replaced by the
linear (laminar) law through the same point, as hydraulic simulators do, so that
the flow's slope stays finite when a metering edge closes against the load
(p_L -> +-p_s); above it the flow is the turbulent law exactly.

The functions are numba-compiled kernels, called by the plant step
(:mod:`heavecomp.plant`) and, from Python, by the tests.
"""

from __future__ import annotations

import math

import numba

__all__ = ["signed_sqrt", "orifice_flow", "amplifier", "orifice_coefficients", "DP_LAMINAR"]

DP_LAMINAR = 1.0e5  # [Pa] pressure drop below which the orifice law turns laminar


@numba.njit(cache=True, inline="always", error_model="numpy")
def signed_sqrt(dp: float, dp_laminar: float) -> float:
    """sgn(dp) sqrt(|dp|) above ``dp_laminar``, the laminar line dp / sqrt(dp_laminar) below.

    Continuous (and odd); its slope is 1/sqrt(dp_laminar) at 0, so an orifice's
    flow-pressure slope stays finite when its pressure drop vanishes.
    """
    a = abs(dp)
    if a >= dp_laminar:
        r = math.sqrt(a)
        return r if dp > 0.0 else -r
    return dp / math.sqrt(dp_laminar)


@numba.njit(cache=True, inline="always", error_model="numpy")
def orifice_flow(x: float, p_l: float, p_s: float, k_v: float, c_v: float,
                 dp_laminar: float) -> float:
    """Load flow Q_L of the critically centred 4-way valve [m^3/s].

    Parameters
    ----------
    x : float
        Spool opening, normalised (|x| <= 1) [-].
    p_l : float
        Load pressure p_L [Pa].
    p_s : float
        Supply pressure [Pa].
    k_v : float
        C_d w / sqrt(rho): flow of the fully open valve per sqrt(Pa) of drop
        [m^3/s per sqrt(Pa)].
    c_v : float
        Laminar leakage across the lands [m^3/(s Pa)].
    dp_laminar : float
        Pressure drop below which the flow turns laminar [Pa].
    """
    dp = p_s - p_l if x >= 0.0 else p_s + p_l
    return k_v * x * signed_sqrt(dp, dp_laminar) - c_v * p_l


@numba.njit(cache=True, inline="always", error_model="numpy")
def amplifier(u: float, payout_gain: float) -> float:
    """Spool opening commanded by the valve amplifier for command ``u`` [-].

    Direction gains: 1 for hoisting (u < 0), ``payout_gain`` for paying out; the
    opening saturates at +-1 (the spool's end).
    """
    x = u * payout_gain if u > 0.0 else u
    return min(max(x, -1.0), 1.0)


def orifice_coefficients(x: float, p_l: float, p_s: float, k_v: float, c_v: float = 0.0,
                         dp_laminar: float = DP_LAMINAR) -> tuple[float, float]:
    """Flow gain K_q and flow-pressure coefficient K_c at the operating point (x, p_L).

    The analytic slopes of :func:`orifice_flow` (Merritt's valve coefficients), with
    the laminar regularisation: K_q = dQ_L/dx, K_c = -dQ_L/dp_L.

    Returns
    -------
    tuple of float
        (K_q [m^3/s per unit opening], K_c [m^3/(s Pa)]).
    """
    s = 1.0 if x >= 0.0 else -1.0
    dp = p_s - s * p_l
    root = signed_sqrt(dp, dp_laminar)
    # d root / d dp: 1 / (2 sqrt|dp|) on the turbulent branch, 1 / sqrt(dp_laminar) below
    droot = 0.5 / math.sqrt(abs(dp)) if abs(dp) >= dp_laminar else 1.0 / math.sqrt(dp_laminar)
    k_q = k_v * root
    k_c = k_v * x * droot * s + c_v  # d dp / d p_L = -s
    return float(k_q), float(k_c)
