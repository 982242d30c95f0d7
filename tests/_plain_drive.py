"""The winch drive written a second time, plainly, for scipy's ``solve_ivp``.

A test reference that shares no code with :mod:`heavecomp.plant` (the compiled sub-step,
its exponential integrator, its RK4 pieces) or :mod:`heavecomp.valve`: the equations are
read from the docstrings of :mod:`heavecomp.hydraulics`, :mod:`heavecomp.valve` and
:mod:`heavecomp.plant` and written out here, and only the *primary* fields of the
parameter dataclasses (:class:`heavecomp.hydraulics.HydraulicWinch`, its ``spec``) are
read; every derived number (effective radius, inertia, holding pressure, valve size,
amplifier gain, K_q, K_c, relief coefficient) is computed again from the formulas in
those docstrings (:func:`drive_numbers`).

State x = (x_v [-], p_L [Pa], theta [rad], omega [rad/s]) per motor, x_v the spool in
command units:

- spool lag:          T_v dx_v/dt = sat(u) - x_v, sat the amplifier's saturation
  (orifice: -1 <= u, g_out u <= 1; linear: |u| <= 1)
- orifice valve:      Q = K_v g(x_v) x_v sgn(dp) sqrt|dp|, dp = p_s - sgn(x_v) p_L,
  laminar dp / sqrt(1 bar) below 1 bar, g = g_out paying out (x_v > 0) else 1
  (Merritt eq. 5-22, :mod:`heavecomp.valve`)
- linear valve:       Q = K_q x_v - K_c (p_L - p_hold (g + a_P) / g)   (eq. 1, deviations)
- relief valves:      Q -= K_r (|p_L| - p_relief) sgn(p_L) above the setting
- continuity, eq. 2:  dp_L/dt = 4 beta_e / V_t (Q - (C_v + C_tM) p_L - D_M omega)
- torque, eq. 3:      J domega/dt = D_M p_L - B_M omega + m r_eff (g + a_P) / n_motors
- dtheta/dt = omega;  y = r_eff theta, v = r_eff omega.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

GRAVITY = 9.81  # [m/s^2] (hydraulics.GRAVITY's value, written again)
DP_LAMINAR = 1.0e5  # [Pa] "below 1 bar of pressure drop the flow is laminar" (valve.py)


def drive_numbers(w) -> dict[str, float]:
    """The drive's derived numbers from the primary fields of ``w`` (a HydraulicWinch),
    by the formulas of its docstrings (SI units)."""
    s = w.spec
    r_eff = s.max_speed / s.max_motor_speed  # v_max / omega_max [m/rad]
    i_gear = w.drum_radius / (w.n_falls * r_eff)
    inertia = w.motor_inertia + (w.drum_inertia / i_gear**2
                                 + w.load_mass * r_eff**2) / w.n_motors
    dm = s.motor_displacement
    p_hold = -w.load_mass * GRAVITY * r_eff / w.n_motors / dm
    p_hoist = abs(p_hold) + w.viscous_damping * s.max_motor_speed / dm
    leak = w.valve_leakage + w.motor_leakage
    ps, ph = w.supply_pressure, abs(p_hold)
    # the fully open valve hoists the rated load at top speed
    kv = w.flow_gain_scale * (dm * s.max_motor_speed + leak * p_hoist) / math.sqrt(
        ps - p_hoist)
    kq = kv * math.sqrt(ps - ph)
    q_op = dm * w.operating_speed / r_eff
    kc = 0.5 * (q_op / (2.0 * (ps - ph)) + q_op / (2.0 * (ps + ph)))
    if w.flow_pressure_coefficient is not None:
        kc = w.flow_pressure_coefficient - leak
    return {
        "r_eff": r_eff, "inertia": inertia, "dm": dm, "p_hold": p_hold, "leak": leak,
        "kv": kv, "payout": math.sqrt((ps - ph) / (ps + ph)), "kq": kq, "kc": kc,
        "kr": dm * s.max_motor_speed / (0.1 * w.relief_pressure),
        "hold_spool": leak * p_hold / kq, "c4": 4.0 * w.bulk_modulus / w.chamber_volume,
        "load": w.load_mass * r_eff / w.n_motors, "ps": ps, "pr": w.relief_pressure,
        "bm": w.viscous_damping, "tv": w.valve_time_constant,
    }


def saturate(u: float, d: dict, orifice: bool) -> float:
    """The command as the spool's end lets it through."""
    if orifice:
        return min(max(u, -1.0), 1.0 / d["payout"])
    return min(max(u, -1.0), 1.0)


def rhs(t: float, x, u: float, accel: float, d: dict, orifice: bool) -> list[float]:
    """dx/dt of the drive under spool command ``u`` (saturated) and load g + a_P."""
    xv, p, _, om = x
    if orifice:
        dp = d["ps"] - p if xv >= 0.0 else d["ps"] + p
        root = (math.copysign(math.sqrt(abs(dp)), dp) if abs(dp) >= DP_LAMINAR
                else dp / math.sqrt(DP_LAMINAR))
        q = d["kv"] * (d["payout"] if xv > 0.0 else 1.0) * xv * root
    else:
        q = d["kq"] * xv - d["kc"] * (p - d["p_hold"] * accel / GRAVITY)
    excess = abs(p) - d["pr"]
    if excess > 0.0:
        q -= math.copysign(d["kr"] * excess, p)
    return [(u - xv) / d["tv"],
            d["c4"] * (q - d["leak"] * p - d["dm"] * om),
            om,
            (d["dm"] * p - d["bm"] * om + d["load"] * accel) / d["inertia"]]


def integrate(w, orifice: bool, u_trace: np.ndarray, az: np.ndarray, dt: float,
              delay: float, k_on: int, k_end: int, rtol: float = 1e-9,
              max_step: float = 1e-3) -> dict[str, np.ndarray]:
    """y, v, p at the samples k_on .. k_end of the drive fed the commands ``u_trace``, and
    the largest |p_L| the solver's steps reach from each sample to the next ("p_peak").

    From the holding equilibrium at t_on = k_on dt (the winch braked before), period by
    period (each period's inputs are constant, so each is one smooth initial-value
    problem): the command applied on [t_k, t_k + dt) is the one sent ``delay`` earlier
    (zero-order hold, a whole number ``m`` of periods here: u[k - m], the holding spool
    before engagement), the load m (g + a_P) with a_P the mean of the tip's
    accelerations at the period's two ends (the loop's sampling of a_P,
    :func:`heavecomp.plant.drive_period`). LSODA (it switches to BDF where the problem
    is stiff: a relief valve, a closing metering edge), ``rtol``, ``max_step`` [s].
    """
    d = drive_numbers(w)
    m = int(round(delay / dt))
    if abs(m * dt - delay) > 1e-12:
        raise ValueError("this reference takes a whole number of periods of dead time")
    x = np.array([d["hold_spool"], d["p_hold"], 0.0, 0.0])
    n = k_end - k_on + 1
    y, v, p, peak = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    atol = [1e-9, 1.0, 1e-9, 1e-7]
    for j in range(n):
        k = k_on + j
        y[j], v[j], p[j] = d["r_eff"] * x[2], d["r_eff"] * x[3], x[1]
        peak[j] = abs(x[1])
        if k == k_end:
            break
        u = u_trace[k - m] if k - m >= k_on else d["hold_spool"]
        u = saturate(u, d, orifice)
        accel = GRAVITY + 0.5 * (az[k] + az[k + 1])
        sol = solve_ivp(rhs, (k * dt, (k + 1) * dt), x, method="LSODA", rtol=rtol,
                        atol=atol, max_step=max_step, args=(u, accel, d, orifice))
        x = sol.y[:, -1]
        peak[j] = np.max(np.abs(sol.y[1]))
    return {"y": y, "v": v, "p": p, "p_peak": peak}
