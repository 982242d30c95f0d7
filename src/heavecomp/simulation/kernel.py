"""The compiled engine: the loop of :mod:`heavecomp.simulation.reference` in numba.

The controller's period is that of :func:`heavecomp.control.compiled.measure` and
:func:`~heavecomp.control.compiled.command`, which
:class:`~heavecomp.control.compiled.CompiledController` runs on a real winch, called
here in their parts (the same kernels: ``differentiate_``, ``acquire_``,
``forecast_``, ``law_``, ``delay_push``, ``smith_update``) so that the parts that
take arrays run only for controllers with a predictor: an array handed to an
inlined numba function costs reference counting (atomic operations) in every period;
the plant is :func:`heavecomp.plant.plant_step` (orifice or linear drive in
sub-steps of <= 1 ms, relief valves, end stop, spool saturation) behind the
loop's dead time, its arrays in :class:`PlantArrays`. A test checks the engine
against the readable reference sample by sample.

The loop runs over chunks of samples, its whole state kept in the arrays, so
that a long run can synthesise the crane-tip motion and reduce the traces to
metrics one chunk at a time (:mod:`heavecomp.simulation.stream`): memory stays
flat however long the run.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from heavecomp.control.compiled import (
    CompiledController,
    ControllerArrays,
    acquire_,
    delay_push,
    differentiate_,
    forecast_,
    law_,
    load_params,
    load_smith,
    load_state,
    reengage_,
    smith_update,
    store_smith,
    store_state,
)
from heavecomp.hydraulics import GRAVITY
from heavecomp.plant import PlantParams, plant_step
from heavecomp.simulation.setup import FAULT, OPERATOR_LIMITED, RunSetup, Traces

__all__ = ["PlantArrays", "plant_arrays", "run_chunk", "run_fast", "Engine"]

# loop parameter vector
(Q_DT, Q_TAU, Q_OP_SPEED, Q_T_ON, Q_U_PLANT, Q_IP, Q_OP_LIMITED) = range(7)


class PlantArrays(NamedTuple):
    """The true drive and loop dead time (``q``: loop parameters and ring index).

    ``pp`` and ``lin`` are the plant step's parameters and sub-step matrices
    (:class:`heavecomp.plant.Plant`), ``x`` its state, ``ring`` the dead time's
    delay line of commands.
    """

    q: np.ndarray
    pp: PlantParams
    lin: np.ndarray
    x: np.ndarray
    ring: np.ndarray


def plant_arrays(setup: RunSetup) -> PlantArrays:
    """The true drive of ``setup`` at its holding equilibrium."""
    sc, plant = setup.scenario, setup.plant
    w = plant.winch
    q = np.array([sc.system.dt, plant.dead_time.delay, sc.operator_speed, sc.t_on, w.hold_spool,
                  0.0,
                  0.0])
    return PlantArrays(q, plant.params(), plant.linear_stack, plant.x_hold,
                       np.full(plant.dead_time.whole + 1, w.hold_spool))


@numba.njit(cache=True, error_model="numpy")
def run_chunk(c, pl, zm, az, pz, pv, k0, n, y_out, v_out, u_out, p_out, flag_out, pk_out,
              vk_out):
    """Engaged samples k0 .. k0 + len(zm) - 1 of an n-sample run, in place.

    ``az`` has one sample more than ``zm`` (the plant step from k to k + 1 uses
    the mean acceleration of both ends) unless the chunk ends the run.
    """
    # the loop is compiled twice: without the Kalman filter and AR acquisition when the
    # controller has neither (their mere presence in the loop costs about 1.5x)
    _, mp = load_params(c)
    if mp.use_kf == 0.0 and c.a.shape[0] == 0:
        _run(c, pl, zm, az, pz, pv, k0, n, y_out, v_out, u_out, p_out, flag_out, pk_out,
             vk_out, False)
    else:
        _run(c, pl, zm, az, pz, pv, k0, n, y_out, v_out, u_out, p_out, flag_out, pk_out,
             vk_out, True)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _run(c, pl, zm, az, pz, pv, k0, n, y_out, v_out, u_out, p_out, flag_out, pk_out, vk_out,
         acquire):
    q = pl.q
    x = pl.x
    pp = pl.pp
    lin = pl.lin
    dt = q[Q_DT]
    op_speed = q[Q_OP_SPEED]
    op_flag = OPERATOR_LIMITED if q[Q_OP_LIMITED] != 0.0 else 0
    t_on = q[Q_T_ON]
    tau = q[Q_TAU]
    r_eff = pp.effective_radius
    ring = pl.ring
    # the controller's arrays, unpacked once (member access inside the loop costs refcounts)
    lp, mp = load_params(c)
    ca, cP, chist, cfc = c.a, c.P, c.hist, c.fc
    m, cst, im = load_state(c.s)  # the state as locals for the whole chunk (see load_state)
    ip = int(q[Q_IP])
    kf_phi, kf_gain, kf_c, kf_x, kf_tmp = c.kf_phi, c.kf_gain, c.kf_c, c.kf_x, c.kf_tmp
    sm, cring, xh, ca0, cP0 = c.smith, c.ring, c.xh, c.a0, c.P0
    xf, xs = load_smith(c.xf, c.xs)
    kf_rowp, kf_rowv = c.kf_rowp, c.kf_rowv
    split = c.split
    for j in range(zm.shape[0]):
        k = k0 + j
        t = k * dt
        y = r_eff * x[2]
        v = r_eff * x[3]
        y_out[j] = y
        v_out[j] = v
        p_out[j] = x[1]
        zk = zm[j]
        # the period of compiled.measure_ and command_, in their parts: the parts that
        # take arrays only where the controller has a predictor (``acquire``)
        v_est, zk, m = differentiate_(mp, m, zk)
        fc_ref = (0.0, 0.0)
        if acquire:
            m = acquire_(mp, m, ca, cP, chist, cfc, kf_phi, kf_gain, kf_c, kf_x, kf_tmp, k, zk)
            fc_ref = forecast_(mp, m, cfc, kf_x, kf_rowp, kf_rowv, k)
        op_y = op_speed * (t - t_on) if op_speed != 0.0 else 0.0
        u, cst = law_(lp, mp, m, cst, sm, xf, xs, k, zk, v_est, y, v, op_y, op_speed, fc_ref,
                      pz[j], pv[j])
        if cst.reset != 0.0:  # re-engaging after a fault (controller.health)
            im, xf, xs, cst = reengage_(cst, xh, cring, ca, cP, chist, cfc, ca0, cP0, kf_x, zk,
                                        u)
        u1c, u2c, im = delay_push(cring, im, u)
        xf, xs = smith_update(sm, xf, xs, u, u1c, u2c, split)
        u_out[j] = u
        # the controller's speed limit (8), stroke guard (16), fail-safe after a fault (32)
        ctrl_flags = (int(cst.limited) << 3) | (FAULT if cst.fault != 0.0 else 0) | op_flag
        if k == n - 1:
            flag_out[j] = ctrl_flags
            pk_out[j] = abs(x[1])
            vk_out[j] = abs(v)
            break
        # plant with the loop dead time
        u1 = ring[ip]
        ring[ip] = u
        ip += 1
        if ip == ring.shape[0]:
            ip = 0
        # the operator's travel as delivered: his command reaches the winch tau later
        op0 = op_speed * max(t - t_on - tau, 0.0) if op_speed != 0.0 else 0.0
        op1 = op_speed * max(t + dt - t_on - tau, 0.0) if op_speed != 0.0 else 0.0
        f = plant_step(pp, lin, x, u1, ring[ip], GRAVITY + 0.5 * (az[j] + az[j + 1]), op0,
                       op1)
        flag_out[j] = f | ctrl_flags
        pk_out[j] = max(x[5], abs(p_out[j]))
        vk_out[j] = max(r_eff * x[6], abs(v))
    store_state(c.s, m, cst, im)
    store_smith(c.xf, c.xs, xf, xs)
    q[Q_IP] = ip


class Engine:
    """One run on the compiled engine, fed chunk by chunk.

    Parameters
    ----------
    setup : RunSetup
        The run (its ``motion`` is not used: chunks bring the samples).
    """

    def __init__(self, setup: RunSetup) -> None:
        self.setup = setup
        self.ctrl = CompiledController.from_controller(setup.new_controller(), simulation=True)
        self.plant = plant_arrays(setup)
        self.n = setup.n
        self.k_on, self.k_off = setup.k_on, setup.k_off
        self.k = 0

    @property
    def operator_speed(self) -> float:
        """The operator's hoisting speed as delivered [m/s] (decided at engagement)."""
        return float(self.plant.q[Q_OP_SPEED])

    @property
    def arrays(self) -> ControllerArrays | None:
        """The controller's arrays (None before engagement)."""
        return self.ctrl.arrays

    def feed(self, zm: np.ndarray, az: np.ndarray, pz: np.ndarray, pv: np.ndarray,
             out: Traces) -> None:
        """Run the next ``len(zm)`` samples; write their traces into ``out`` (same length).

        ``az`` must have one sample more than ``zm`` unless the chunk ends the run.
        """
        L = zm.shape[0]
        k0 = self.k
        j_on = max(0, min(L, self.k_on - k0))
        if j_on:  # winch braked at the holding equilibrium; the controller observes
            x = self.plant.x
            r_eff = self.plant.pp.effective_radius
            out.y[:j_on] = r_eff * x[2]
            out.v[:j_on] = r_eff * x[3]
            out.p[:j_on] = x[1]
            out.p_peak[:j_on] = abs(x[1])
            out.v_peak[:j_on] = abs(r_eff * x[3])
            out.u[:j_on] = self.plant.q[Q_U_PLANT]
            out.flags[:j_on] = 0
            self.ctrl.observe_many(zm[:j_on])
        if j_on < L:
            if not self.ctrl.engaged:
                # operator priority, decided on the training window alone
                speed, limited = self.setup.operator_limit(self.ctrl.observed)
                self.plant.q[Q_OP_SPEED] = speed
                self.plant.q[Q_OP_LIMITED] = float(limited)
                self.ctrl.engage(self.setup.scenario.t_on, self.plant.q[Q_U_PLANT])
                if self.k_off < self.n:
                    self.ctrl.schedule_off(self.k_off)
            run_chunk(self.ctrl.arrays, self.plant, zm[j_on:], az[j_on:], pz[j_on:],
                      pv[j_on:], k0 + j_on, self.n, out.y[j_on:], out.v[j_on:], out.u[j_on:],
                      out.p[j_on:], out.flags[j_on:], out.p_peak[j_on:], out.v_peak[j_on:])
        self.k = k0 + L
        self.ctrl.k = self.k


def run_fast(setup: RunSetup) -> Traces:
    """Run ``setup`` on the compiled engine and return full traces."""
    m = setup.motion
    eng = Engine(setup)
    tr = Traces.empty(setup.n, setup.scenario.system.dt)
    eng.feed(*(np.ascontiguousarray(a) for a in (m.z_meas, m.az, m.preview_z, m.preview_vz)),
             tr)
    ctrl = eng.ctrl
    tr.ar_order = ctrl._py.ar.order if ctrl._py.ar is not None else 0
    tr.operator_speed = eng.operator_speed
    return tr
