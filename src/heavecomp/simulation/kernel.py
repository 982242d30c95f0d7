"""The compiled engine: the loop of :mod:`heavecomp.simulation.reference` in numba.

Each period is the controller's :func:`heavecomp.control.period.period`, the kernel
:class:`~heavecomp.control.compiled.CompiledController` runs on a real winch (on the
same arrays), compiled twice: with its predictors' part for controllers that have a
predictor and without it for the others (the part that takes arrays costs reference
counting in every period), then the true drive's :func:`heavecomp.plant.drive_period`
(the command through the loop's dead time, orifice or linear drive in sub-steps of
<= 1 ms, relief valves, end stop, spool saturation), its arrays in
:class:`PlantArrays`. The twin checks of the tests run the real-time object in the
readable loop against this engine, sample by sample.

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
    load_params,
    load_smith,
    load_state,
    predictor_arrays,
    store_state,
)
from heavecomp.control.period import Inputs, period
from heavecomp.plant import DriveLoop, PlantParams, drive_period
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
    if mp.use_kf == 0.0 and c.ar.shape[1] == 0:
        _run(c, pl, zm, az, pz, pv, k0, n, y_out, v_out, u_out, p_out, flag_out, pk_out,
             vk_out, None, False)
    else:
        _run(c, pl, zm, az, pz, pv, k0, n, y_out, v_out, u_out, p_out, flag_out, pk_out,
             vk_out, predictor_arrays(c), True)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _run(c, pl, zm, az, pz, pv, k0, n, y_out, v_out, u_out, p_out, flag_out, pk_out, vk_out,
         pa, predictors):
    q = pl.q
    x, pp, lin, ring = pl.x, pl.pp, pl.lin, pl.ring
    dt = q[Q_DT]
    op_speed = q[Q_OP_SPEED]
    op_flag = OPERATOR_LIMITED if q[Q_OP_LIMITED] != 0.0 else 0
    t_on = q[Q_T_ON]
    loop = DriveLoop(dt, q[Q_TAU], t_on, op_speed)
    r_eff = pp.effective_radius
    ip = int(q[Q_IP])
    # the controller's bundles, loaded once: its state as locals for the whole chunk
    # (see compiled.load_state), its arrays unpacked (member access in the loop costs
    # reference counting; ``pa``: its predictors' arrays, None without a predictor)
    lp, mp = load_params(c)
    sm = load_smith(c.smith)
    st = load_state(c.s)
    line = c.line
    for j in range(zm.shape[0]):
        k = k0 + j
        t = k * dt
        y = r_eff * x[2]
        v = r_eff * x[3]
        y_out[j] = y
        v_out[j] = v
        p_out[j] = x[1]
        # the controller's period (the operator's commanded travel: from t_on on)
        op_y = op_speed * (t - t_on) if op_speed != 0.0 else 0.0
        u, st = period(lp, mp, sm, st, line, pa,
                       Inputs(k, zm[j], y, v, op_y, op_speed, pz[j], pv[j]), predictors)
        u_out[j] = u
        # the controller's speed limit (8), stroke guard (16), fail-safe after a fault (32)
        cs = st.law
        ctrl_flags = (int(cs.limited) << 3) | (FAULT if cs.fault != 0.0 else 0) | op_flag
        if k == n - 1:
            flag_out[j] = ctrl_flags
            pk_out[j] = abs(x[1])
            vk_out[j] = abs(v)
            break
        # the true drive behind the loop's dead time
        f, ip = drive_period(pp, lin, x, ring, ip, loop, t, u, az[j], az[j + 1])
        flag_out[j] = f | ctrl_flags
        pk_out[j] = max(x[5], abs(p_out[j]))
        vk_out[j] = max(r_eff * x[6], abs(v))
    store_state(c.s, st)
    q[Q_IP] = ip


def _read_only(a: np.ndarray) -> np.ndarray:
    """A read-only view of the input ``a`` (C-contiguous float64).

    numba compiles a function once per argument type, and an array's type includes
    whether it is writeable: a synthetic sea's samples are read-only, a faulted or
    streamed chunk's are not. Each variant of :func:`run_chunk` costs ~75 s to compile
    from a cold cache, so its inputs always come as the one variant.
    """
    a = np.ascontiguousarray(a, dtype=float)
    if a.flags.writeable:
        a = a.view()
        a.flags.writeable = False
    return a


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
            run_chunk(self.ctrl.arrays, self.plant, _read_only(zm[j_on:]),
                      _read_only(az[j_on:]), _read_only(pz[j_on:]), _read_only(pv[j_on:]),
                      k0 + j_on, self.n, out.y[j_on:], out.v[j_on:], out.u[j_on:],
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
