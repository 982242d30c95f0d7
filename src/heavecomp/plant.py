"""The winch drive in discrete time: the controllers' linear model and the true plant.

:class:`DiscreteDrive` holds the zero-order-hold matrices of the linear model
:func:`heavecomp.hydraulics.state_space` for one controller period, split at
the fractional part of the dead time (see :mod:`heavecomp.delay`): the internal
model of the Smith predictor, the tuning and the margins.

:class:`Plant` and :func:`plant_step` are the true drive of a run: the orifice
valve (:mod:`heavecomp.valve`) or the linear model, integrated in sub-steps of
at most 1 ms, with the relief valves, the end stop and the spool's saturation
acting at every sub-step and reported as limit flags.

:func:`drive_period` is one period of that drive in the loop, written once: the command
through the loop's dead time (a ring of commands), the load m (g + a_P) with the mean
crane-tip acceleration of the period's two ends, the operator's hoisting as the drive
receives it (a dead time late; the end stop is relative to it), then
:func:`plant_step`. The simulation engine, the readable reference loop and the live
simulator all step the drive through it (:class:`DriveLoop` holds what it needs
besides the drive).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numba
import numpy as np

from heavecomp.caches import CACHES
from heavecomp.delay import DeadTime
from heavecomp.hydraulics import GRAVITY, HydraulicWinch, discretize, state_space
from heavecomp.valve import orifice_flow

__all__ = ["DiscreteDrive", "Plant", "PlantParams", "plant_step", "PLANTS", "RELIEF",
           "END_STOP", "SPOOL_SATURATION", "drive_of", "plant_of", "DriveLoop",
           "drive_period", "delivered_travel"]


@dataclass(frozen=True)
class DiscreteDrive:
    """Exact discretisation of the drive for period ``dt`` and dead time ``dead_time``.

    Attributes
    ----------
    winch : HydraulicWinch
        The drive.
    dead_time : DeadTime
        Loop dead time (its fraction sets where a step is split).
    phi_a, gam_a : np.ndarray
        ZOH matrices over the first ``fraction * dt`` of a step.
    phi_b, gam_b : np.ndarray
        ZOH matrices over the rest of the step.
    c_pos : np.ndarray
        Output row: hook compensation displacement y = r_eff theta [m].
    c_vel : np.ndarray
        Output row: hook compensation speed v = r_eff omega [m/s].
    x_hold : np.ndarray
        Equilibrium state holding the load still at y = 0.
    """

    winch: HydraulicWinch
    dead_time: DeadTime
    phi_a: np.ndarray
    gam_a: np.ndarray
    phi_b: np.ndarray
    gam_b: np.ndarray
    c_pos: np.ndarray
    c_vel: np.ndarray
    x_hold: np.ndarray

    @classmethod
    def build(cls, winch: HydraulicWinch, dead_time: DeadTime) -> DiscreteDrive:
        """Discretise ``winch`` for the period and dead time of ``dead_time``."""
        a, b = state_space(winch)
        f = dead_time.fraction
        phi_a, gam_a = discretize(a, b, f * dead_time.dt)
        phi_b, gam_b = discretize(a, b, (1.0 - f) * dead_time.dt)
        r = winch.effective_radius
        x_hold = np.array([winch.hold_spool, winch.holding_pressure, 0.0, 0.0])
        return cls(
            winch=winch,
            dead_time=dead_time,
            phi_a=phi_a,
            gam_a=gam_a,
            phi_b=phi_b,
            gam_b=gam_b,
            c_pos=np.array([0.0, 0.0, r, 0.0]),
            c_vel=np.array([0.0, 0.0, 0.0, r]),
            x_hold=x_hold,
        )

    @property
    def dt(self) -> float:
        """Controller period [s]."""
        return self.dead_time.dt

    def step(self, x: np.ndarray, u_first: float, u_second: float, accel: float) -> np.ndarray:
        """Advance one period: ``u_first`` for the first fraction, then ``u_second``.

        Parameters
        ----------
        x : np.ndarray
            State (x_v, p_L, theta, omega) at t_k.
        u_first, u_second : float
            Delayed spool commands (from :meth:`heavecomp.delay.DelayLine.push`).
        accel : float
            g + a_P over the step [m/s^2] (held constant).

        Returns
        -------
        np.ndarray
            State at t_k + dt (a new array).
        """
        x = self.phi_a @ x + self.gam_a @ np.array([u_first, accel])
        return self.phi_b @ x + self.gam_b @ np.array([u_second, accel])

    def output(self, x: np.ndarray, speed: bool) -> float:
        """Controlled variable of ``x``: hook speed [m/s] if ``speed`` else displacement [m]."""
        return float((self.c_vel if speed else self.c_pos) @ x)




# ---------------------------------------------------------------------------------------
# The true plant: orifice (or linear) drive, resolved at <= 1 ms, with its limits
# ---------------------------------------------------------------------------------------

PLANTS = ("orifice", "linear")

# bits of the limit flags a plant step returns (and the traces keep per sample)
RELIEF, END_STOP, SPOOL_SATURATION = 1, 2, 4


class PlantParams(NamedTuple):
    """The true drive as the compiled plant step reads it (SI units, flags 0/1).

    Built by :meth:`Plant.params` from a :class:`~heavecomp.hydraulics.HydraulicWinch`;
    field names follow the winch's.
    """

    orifice: float
    supply_pressure: float
    relief_pressure: float
    relief_coefficient: float  # K_r [m^3/(s Pa)]
    c4: float  # 4 beta_e / V_t [Pa/m^3]
    motor_displacement: float
    leakage: float  # C_v + C_tM
    valve_leakage: float
    motor_leakage: float
    valve_coefficient: float
    payout_gain: float
    dp_laminar: float
    flow_gain: float  # K_q of the linear model
    valve_kc: float  # K_c of the linear model (its valve part)
    p_load_per_accel: float  # p_hold / g [Pa per m/s^2]
    inertia: float
    viscous_damping: float
    load_per_accel: float  # m r_eff / n_motors [N m per m/s^2]
    valve_time_constant: float
    effective_radius: float
    stroke: float
    end_stop: float
    h_a: float  # sub-step before the dead time's fraction [s]
    h_b: float  # sub-step after it [s]
    n_a: float  # number of sub-steps of h_a
    n_b: float  # number of sub-steps of h_b


@dataclass(frozen=True)
class Plant:
    """The true drive of a run: which valve model, how finely it is resolved.

    Parameters
    ----------
    winch : HydraulicWinch
        The drive.
    dead_time : DeadTime
        Loop dead time and controller period (a period is split at its fraction).
    kind : str
        "orifice" (the nonlinear valve of :mod:`heavecomp.valve`, default) or
        "linear" (the paper's eq. (1)-(4), :func:`heavecomp.hydraulics.state_space`).
    max_step : float
        Longest integration step [s]: relief valves, end stop, spool saturation and
        the orifice are resolved at this step (AHC-Bench: <= 1 ms). The orifice
        drive is integrated by the classical Runge-Kutta method, the linear one
        exactly (zero-order hold over each sub-step).
    end_stop : bool
        Whether the hard end stop at +-stroke acts (False: the stroke guard alone).
    """

    winch: HydraulicWinch
    dead_time: DeadTime
    kind: str = "orifice"
    max_step: float = 1.0e-3
    end_stop: bool = True

    def __post_init__(self) -> None:
        from heavecomp._validation import require_choice, require_range

        require_choice("plant", self.kind, PLANTS)
        require_range("max_step [s]", self.max_step, 1e-6, 0.1)

    @property
    def substeps(self) -> tuple[int, int, float, float]:
        """(n_a, n_b, h_a, h_b): sub-steps before and after the dead time's fraction."""
        dt, f = self.dead_time.dt, self.dead_time.fraction
        t_a, t_b = f * dt, (1.0 - f) * dt
        n_a = int(math.ceil(t_a / self.max_step - 1e-9)) if t_a > 0.0 else 0
        n_b = max(1, int(math.ceil(t_b / self.max_step - 1e-9)))
        return n_a, n_b, (t_a / n_a if n_a else 0.0), t_b / n_b

    def params(self) -> PlantParams:
        """The :class:`PlantParams` of this plant."""
        from heavecomp.valve import DP_LAMINAR

        w = self.winch
        n_a, n_b, h_a, h_b = self.substeps
        return PlantParams(
            orifice=1.0 if self.kind == "orifice" else 0.0,
            supply_pressure=w.supply_pressure,
            relief_pressure=w.relief_pressure,
            relief_coefficient=w.relief_coefficient,
            c4=4.0 * w.bulk_modulus / w.chamber_volume,
            motor_displacement=w.motor_displacement,
            leakage=w.leakage,
            valve_leakage=w.valve_leakage,
            motor_leakage=w.motor_leakage,
            valve_coefficient=w.valve_coefficient,
            payout_gain=w.payout_gain,
            dp_laminar=DP_LAMINAR,
            flow_gain=w.flow_gain,
            valve_kc=w.kce - w.leakage,
            p_load_per_accel=w.holding_pressure / GRAVITY,
            inertia=w.inertia,
            viscous_damping=w.viscous_damping,
            load_per_accel=w.load_mass * w.effective_radius / w.n_motors,
            valve_time_constant=w.valve_time_constant,
            effective_radius=w.effective_radius,
            stroke=w.spec.stroke,
            end_stop=1.0 if self.end_stop else 0.0,
            h_a=h_a,
            h_b=h_b,
            n_a=float(n_a),
            n_b=float(n_b),
        )

    @cached_property
    def linear_stack(self) -> np.ndarray:
        """(8, 4, 4): ZOH matrices (phi, gam) of one sub-step h_a, of one of h_b, then of
        the whole first part f dt of a period and of the rest (1 - f) dt.

        The input columns of gam are (u, g + a_P, a flow into the motor's lines dQ
        [m^3/s]): the last carries the orifice valve's deviation from the linear model.
        The whole-part matrices step the linear plant in one go where no limit is near.
        """
        a, b = state_space(self.winch)
        b = np.column_stack([b, [0.0, 4.0 * self.winch.bulk_modulus / self.winch.chamber_volume,
                                 0.0, 0.0]])
        n_a, n_b, h_a, h_b = self.substeps
        out = np.zeros((8, 4, 4))
        for i, h in enumerate((h_a, h_b, n_a * h_a, n_b * h_b)):
            out[2 * i], out[2 * i + 1][:, :3] = discretize(a, b, h)
        # the structure the sub-step relies on (plant._segment): the spool's lag decoupled,
        # theta a pure integral of omega
        phi, gam = out[0::2], out[1::2]
        if (np.any(phi[:, 0, 1:] != 0.0) or np.any(gam[:, 0, 1:] != 0.0)
                or np.any(phi[:, :, 2] != np.array([0.0, 0.0, 1.0, 0.0]))):
            raise RuntimeError("the drive's state space lost the structure plant_step assumes")
        return out

    @property
    def x_hold(self) -> np.ndarray:
        """Equilibrium state holding the load still at y = 0 (both valve models).

        (x_v [-], p_L [Pa], theta [rad], omega [rad/s], dQ, peak |p_L|, peak |omega|):
        the fifth entry is the integrator's last orifice deviation [m^3/s] (NaN: none
        yet), the last two the largest |p_L| [Pa] and |omega| [rad/s] over the last
        period's sub-steps (what the period's samples miss between them).
        """
        w = self.winch
        p = w.holding_pressure
        return np.array([w.hold_spool, p, 0.0, 0.0, math.nan, abs(p), 0.0])


@numba.njit(cache=True, inline="always", error_model="numpy")
def _valve_flow(pp, xu, p):
    """Orifice flow for the spool state ``xu`` in command units (amplifier gain inside)."""
    g = pp.payout_gain if xu > 0.0 else 1.0
    return orifice_flow(g * xu, p, pp.supply_pressure, pp.valve_coefficient, 0.0,
                        pp.dp_laminar)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _rhs(pp, x0, x1, x3, ucmd, accel):
    """d(x_v, p_L, omega)/dt of the drive (theta' = omega), relief valves included."""
    d0 = (ucmd - x0) / pp.valve_time_constant
    if pp.orifice != 0.0:
        q = _valve_flow(pp, x0, x1)
    else:  # eq. (1) in deviations about the static load's pressure
        q = pp.flow_gain * x0 - pp.valve_kc * (x1 - pp.p_load_per_accel * accel)
    # cross-port relief valves pass K_r (|p_L| - p_relief) above their setting
    excess = abs(x1) - pp.relief_pressure
    if excess > 0.0:
        q -= pp.relief_coefficient * excess if x1 > 0.0 else -pp.relief_coefficient * excess
    # eq. (2): Q_L = D_M omega + C_tM p_L + V_t/(4 beta_e) dp_L/dt (valve leakage in C_l)
    d1 = pp.c4 * (q - pp.leakage * x1 - pp.motor_displacement * x3)
    # eq. (3): D_M p_L = J domega/dt + B_M omega + T_L, T_L = -m r_eff (g + a_P) / n
    d3 = (pp.motor_displacement * x1 - pp.viscous_damping * x3 + pp.load_per_accel * accel) \
        / pp.inertia
    return d0, d1, d3


@numba.njit(cache=True, inline="always", error_model="numpy")
def _rk4(pp, x0, x1, x2, x3, ucmd, accel, h):
    """One classical Runge-Kutta step of the drive; returns the new state."""
    h2 = 0.5 * h
    a0, a1, a3 = _rhs(pp, x0, x1, x3, ucmd, accel)
    b0, b1, b3 = _rhs(pp, x0 + h2 * a0, x1 + h2 * a1, x3 + h2 * a3, ucmd, accel)
    c0, c1, c3 = _rhs(pp, x0 + h2 * b0, x1 + h2 * b1, x3 + h2 * b3, ucmd, accel)
    d0, d1, d3 = _rhs(pp, x0 + h * c0, x1 + h * c1, x3 + h * c3, ucmd, accel)
    h6 = h / 6.0
    return (x0 + h6 * (a0 + 2.0 * b0 + 2.0 * c0 + d0),
            x1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
            x2 + h6 * (6.0 * x3 + h * (a3 + b3 + c3)),  # theta' = omega at each stage
            x3 + h6 * (a3 + 2.0 * b3 + 2.0 * c3 + d3))


@numba.njit(cache=True, error_model="numpy")
def _rk4_pieces(pp, x0, x1, x2, x3, ucmd, accel, h, lam_h):
    """RK4 over ``h`` in pieces short enough for its stability region (rate x piece < 0.5)."""
    n = max(1, int(math.ceil(lam_h / 0.5)))
    p_peak = abs(x1)
    for _ in range(n):
        x0, x1, x2, x3 = _rk4(pp, x0, x1, x2, x3, ucmd, accel, h / n)
        p_peak = max(p_peak, abs(x1))
    return x0, x1, x2, x3, p_peak


@numba.njit(cache=True, inline="always", error_model="numpy")
def _zoh(m, i, x0, x1, x2, x3, u, accel, dq):
    """Exact sub-step of the linear model: phi = m[i], gam = m[i + 1] (u, g + a_P, dQ).

    (Indexed in place, not through views of m: a view costs reference counting.)"""
    j = i + 1
    return (m[i, 0, 0] * x0 + m[i, 0, 1] * x1 + m[i, 0, 2] * x2 + m[i, 0, 3] * x3
            + m[j, 0, 0] * u + m[j, 0, 1] * accel + m[j, 0, 2] * dq,
            m[i, 1, 0] * x0 + m[i, 1, 1] * x1 + m[i, 1, 2] * x2 + m[i, 1, 3] * x3
            + m[j, 1, 0] * u + m[j, 1, 1] * accel + m[j, 1, 2] * dq,
            m[i, 2, 0] * x0 + m[i, 2, 1] * x1 + m[i, 2, 2] * x2 + m[i, 2, 3] * x3
            + m[j, 2, 0] * u + m[j, 2, 1] * accel + m[j, 2, 2] * dq,
            m[i, 3, 0] * x0 + m[i, 3, 1] * x1 + m[i, 3, 2] * x2 + m[i, 3, 3] * x3
            + m[j, 3, 0] * u + m[j, 3, 1] * accel + m[j, 3, 2] * dq)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _clip_spool(pp, u):
    """The command as the spool takes it, and the SPOOL_SATURATION flag (4) if it clips.

    Orifice drive: the amplifier's opening saturates at the spool's end, |g u| <= 1;
    the linear drive at |u| <= 1.
    """
    if pp.orifice != 0.0:
        if u <= -1.0:
            return -1.0, 4
        if u * pp.payout_gain >= 1.0:
            return 1.0 / pp.payout_gain, 4
        return u, 0
    if abs(u) >= 1.0:
        return min(max(u, -1.0), 1.0), 4
    return u, 0


@numba.njit(cache=True, inline="always", error_model="numpy")
def _segment(pp, lin, i_phi, n, h, x0, x1, x2, x3, dq_prev, u, accel, op, d_op, p_peak,
             w_peak):
    """``n`` sub-steps of length ``h`` under one command ``u`` (the spool's, clipped).

    Each sub-step: the exact step of the linear model, phi = lin[i_phi], gam =
    lin[i_phi + 1] (inputs u, g + a_P, dQ), plus, on the orifice drive, the orifice's
    deviation from it, dQ = Q_orifice(x_v, p_L) - K_q x_v + K_c (p_L - p_load), held
    over the sub-step at its Adams-Bashforth extrapolation to the sub-step's middle,
    1.5 dQ_n - 0.5 dQ_(n-1) (an exponential integrator: exact in the linear part,
    second order in dQ; first order after a relief valve acted or when ``dq_prev``
    is NaN). Two cases are stiff for that explicit treatment and are taken by RK4 in
    pieces short enough for it instead: a metering edge that nearly closes against
    the load (the orifice's slope grows as 1/sqrt(dp)), and a relief valve that
    opens within the sub-step (its flow relieves the line within a fraction of a
    millisecond). Then the end stop.

    The drive's structure is used (and checked by :attr:`Plant.linear_stack`): the
    spool's lag is decoupled (row 0 of phi and gam holds only its own terms) and
    theta is a pure integral of omega (column 2 of phi is e_2), so a sub-step costs
    13 products; the inputs u and g + a_P, constant over the segment, are folded
    once.

    Returns the state, dQ, the relief (1) and end stop (2) flags, the operator's
    travel reached and the peaks of |p_L| and |omega|.
    """
    i, j = i_phi, i_phi + 1  # phi = lin[i], gam = lin[j] (indexed in place: no views)
    c0 = lin[j, 0, 0] * u
    c1 = lin[j, 1, 0] * u + lin[j, 1, 1] * accel
    c2 = lin[j, 2, 0] * u + lin[j, 2, 1] * accel
    c3 = lin[j, 3, 0] * u + lin[j, 3, 1] * accel
    p00 = lin[i, 0, 0]
    p10, p11, p13 = lin[i, 1, 0], lin[i, 1, 1], lin[i, 1, 3]
    p20, p21, p23 = lin[i, 2, 0], lin[i, 2, 1], lin[i, 2, 3]
    p30, p31, p33 = lin[i, 3, 0], lin[i, 3, 1], lin[i, 3, 3]
    g12, g22, g32 = lin[j, 1, 2], lin[j, 2, 2], lin[j, 3, 2]
    p_r = pp.relief_pressure
    orifice = pp.orifice != 0.0
    p_load = pp.p_load_per_accel * accel
    flags = 0
    for _ in range(n):
        s0, s1, s2, s3 = x0, x1, x2, x3
        kc_local = 0.0
        held = 0.0
        stiff = False
        if orifice:
            # the orifice flow and its slope from one square root (as valve.orifice_flow:
            # turbulent above dp_laminar, the laminar line below)
            kv_g = pp.valve_coefficient * (pp.payout_gain if x0 > 0.0 else 1.0)
            dp = pp.supply_pressure - x1 if x0 >= 0.0 else pp.supply_pressure + x1
            adp = abs(dp)
            if adp >= pp.dp_laminar:
                root = math.sqrt(adp)
                sroot = root if dp > 0.0 else -root
            else:
                root = math.sqrt(pp.dp_laminar)
                sroot = dp / root
            dq = kv_g * x0 * sroot - pp.flow_gain * x0 + pp.valve_kc * (x1 - p_load)
            kc_local = kv_g * abs(x0) * 0.5 / root
            lam_h = pp.c4 * abs(kc_local - pp.valve_kc) * h
            if lam_h > 0.5:
                x0, x1, x2, x3, _ = _rk4_pieces(pp, x0, x1, x2, x3, u, accel, h, lam_h)
                dq_prev = math.nan
                stiff = True
            else:
                held = dq if math.isnan(dq_prev) else 1.5 * dq - 0.5 * dq_prev
                dq_prev = dq
        if not stiff:
            x0, x1, x2, x3 = (
                p00 * s0 + c0,
                p10 * s0 + p11 * s1 + p13 * s3 + c1 + g12 * held,
                s2 + p20 * s0 + p21 * s1 + p23 * s3 + c2 + g22 * held,
                p30 * s0 + p31 * s1 + p33 * s3 + c3 + g32 * held,
            )
        if abs(x1) > p_r or abs(s1) > p_r:  # a relief valve opens: the sub-step again, resolved
            lam_h = pp.c4 * (pp.relief_coefficient + kc_local + pp.valve_kc) * h
            x0, x1, x2, x3, pk = _rk4_pieces(pp, s0, s1, s2, s3, u, accel, h, lam_h)
            if pk > p_r:
                flags |= 1  # RELIEF
            dq_prev = math.nan
        op += d_op
        x2, x3, f_e = _end_stop(pp, x2, x3, op)
        flags |= f_e
        p_peak = max(p_peak, abs(x1))
        w_peak = max(w_peak, abs(x3))
    return x0, x1, x2, x3, dq_prev, flags, op, p_peak, w_peak


@numba.njit(cache=True, inline="always", error_model="numpy")
def _end_stop(pp, x2, x3, op):
    """Hard end stop at +-stroke of the compensation travel (relative to the operator's)."""
    y_c = pp.effective_radius * x2 - op
    if pp.end_stop != 0.0 and abs(y_c) > pp.stroke:
        sgn = 1.0 if y_c > 0.0 else -1.0
        x2 = (sgn * pp.stroke + op) / pp.effective_radius
        if x3 * sgn > 0.0:
            x3 = 0.0
        return x2, x3, 2  # END_STOP
    return x2, x3, 0


@numba.njit(cache=True, error_model="numpy")
def plant_step(pp, lin, x, u1, u2, accel, op0, op1):
    """Advance the true drive over one controller period, in place.

    ``x`` is the 7-vector of :attr:`Plant.x_hold`. ``u1`` acts for
    the dead time's fraction of the period, ``u2`` for the rest
    (:class:`heavecomp.delay.DelayLine`); ``accel`` = g + a_P [m/s^2] over the
    period; ``op0``, ``op1`` the operator's delivered travel at its start and end [m]
    (the end stop is relative to it). Relief valves, end stop and spool saturation
    act at every sub-step (<= :attr:`Plant.max_step`).

    Returns
    -------
    int
        The limits that acted (bits :data:`RELIEF`, :data:`END_STOP`,
        :data:`SPOOL_SATURATION`).
    """
    return _plant_step(pp, lin, x, u1, u2, accel, op0, op1)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _plant_step(pp, lin, x, u1, u2, accel, op0, op1):
    """:func:`plant_step`'s body, inlined into :func:`drive_period` (so that a period of
    the loop is one call)."""
    flags = 0
    x0, x1, x2, x3, dq = x[0], x[1], x[2], x[3], x[4]
    n_a = int(pp.n_a)
    if pp.orifice == 0.0 and abs(u1) < 1.0 and abs(u2) < 1.0:
        # the linear plant, far from every limit: the exact step of the whole period
        y0, y1, y2, y3 = x0, x1, x2, x3
        if n_a:
            y0, y1, y2, y3 = _zoh(lin, 4, y0, y1, y2, y3, u1, accel, 0.0)
        y0, y1, y2, y3 = _zoh(lin, 6, y0, y1, y2, y3, u2, accel, 0.0)
        if _far_from_limits(pp, x0, x1, x2, x3, y0, y1, y2, y3, u2, accel, op0, op1):
            x[0], x[1], x[2], x[3] = y0, y1, y2, y3
            x[5], x[6] = max(abs(x1), abs(y1)), max(abs(x3), abs(y3))
            return 0
    n_b = int(pp.n_b)
    d_op = (op1 - op0) / (n_a + n_b)
    op = op0
    p_peak = 0.0
    w_peak = 0.0
    if n_a:  # the dead time's fraction of the period: the older command
        u, f = _clip_spool(pp, u1)
        x0, x1, x2, x3, dq, f_s, op, p_peak, w_peak = _segment(
            pp, lin, 0, n_a, pp.h_a, x0, x1, x2, x3, dq, u, accel, op, d_op, p_peak, w_peak)
        flags |= f | f_s
    u, f = _clip_spool(pp, u2)
    x0, x1, x2, x3, dq, f_s, op, p_peak, w_peak = _segment(
        pp, lin, 2, n_b, pp.h_b, x0, x1, x2, x3, dq, u, accel, op, d_op, p_peak, w_peak)
    flags |= f | f_s
    x[0], x[1], x[2], x[3], x[4], x[5], x[6] = x0, x1, x2, x3, dq, p_peak, w_peak
    return flags


@numba.njit(cache=True, inline="always", error_model="numpy")
def _far_from_limits(pp, x0, x1, x2, x3, y0, y1, y2, y3, u, accel, op0, op1):
    """Whether no limit can act within a period from state x to state y (linear plant).

    The pressure may not come within its largest rate at either end times the period,
    plus 10 % of the setting, of the relief valves; the hook within a period's top
    travel, plus 5 cm, of the end stop. Otherwise the period is re-taken in sub-steps.
    """
    dt = pp.n_a * pp.h_a + pp.n_b * pp.h_b
    rate0 = pp.c4 * abs(pp.flow_gain * x0 - pp.valve_kc * (x1 - pp.p_load_per_accel * accel)
                        - pp.leakage * x1 - pp.motor_displacement * x3)
    rate1 = pp.c4 * abs(pp.flow_gain * y0 - pp.valve_kc * (y1 - pp.p_load_per_accel * accel)
                        - pp.leakage * y1 - pp.motor_displacement * y3)
    if max(abs(x1), abs(y1)) + max(rate0, rate1) * dt > 0.9 * pp.relief_pressure:
        return False
    if pp.end_stop != 0.0:
        r = pp.effective_radius
        travel = max(abs(x3), abs(y3)) * r * dt + 0.05
        if max(abs(r * x2 - op0), abs(r * y2 - op1)) + travel > pp.stroke:
            return False
    return True


class DriveLoop(NamedTuple):
    """The true drive's place in the loop: what a period of it needs besides the drive.

    Attributes
    ----------
    dt : float
        Controller period [s].
    delay : float
        The drive's dead time [s]: a command, and the operator's hoisting command,
        reach it this much later.
    t_on : float
        When the operator's hoisting starts (with compensation) [s].
    op_speed : float
        The operator's hoisting speed as delivered [m/s] (0: none).
    """

    dt: float
    delay: float
    t_on: float
    op_speed: float

    def with_speed(self, op_speed: float) -> DriveLoop:
        """This loop with the operator's delivered speed ``op_speed`` [m/s]."""
        return self._replace(op_speed=float(op_speed))


@numba.njit(cache=True, inline="always", error_model="numpy")
def delivered_travel(loop, t):
    """The operator's hoisting travel the drive has received at ``t`` [m]: his command
    of ``loop.delay`` before, ``op_speed`` from ``t_on`` on (0 without hoisting)."""
    if loop.op_speed == 0.0:
        return 0.0
    return loop.op_speed * max(t - loop.t_on - loop.delay, 0.0)


@numba.njit(cache=True, error_model="numpy")
def drive_period(pp, lin, x, ring, ip, loop, t, u, az0, az1):
    """One period of the true drive in the loop, from ``t`` to ``t + dt``, in place.

    Command ``u`` [-] enters the dead time's delay line ``ring`` (``ip``: index of its
    oldest command, which acts for the dead time's fraction of the period, the next
    oldest for the rest: :class:`heavecomp.delay.DelayLine`); the load is m (g + a_P)
    with a_P the mean of the crane tip's accelerations ``az0``, ``az1`` [m/s^2] at the
    period's two ends; the end stop is relative to the operator's travel as the drive
    receives it (:func:`delivered_travel`) at both ends. Then :func:`plant_step` on
    ``x``.

    Returns
    -------
    flags : int
        The limits that acted (bits :data:`RELIEF`, :data:`END_STOP`,
        :data:`SPOOL_SATURATION`).
    ip : int
        The delay line's new index.
    """
    u1 = ring[ip]
    ring[ip] = u
    ip += 1
    if ip == ring.shape[0]:
        ip = 0
    flags = _plant_step(pp, lin, x, u1, ring[ip], GRAVITY + 0.5 * (az0 + az1),
                        delivered_travel(loop, t), delivered_travel(loop, t + loop.dt))
    return flags, ip


@CACHES.memo("drive", maxsize=32)
def drive_of(winch: HydraulicWinch, delay: float, dt: float) -> DiscreteDrive:
    """The :class:`DiscreteDrive` of ``winch`` with dead time ``delay`` [s] at period
    ``dt`` [s] (cached: ``"drive"``)."""
    return DiscreteDrive.build(winch, DeadTime(delay, dt))


@CACHES.memo("plant", maxsize=32)
def plant_of(winch: HydraulicWinch, delay: float, dt: float, kind: str, max_step: float,
             end_stop: bool) -> Plant:
    """The true drive :class:`Plant` (cached: ``"plant"``; one per drive)."""
    return Plant(winch, DeadTime(delay, dt), kind=kind, max_step=max_step, end_stop=end_stop)
