"""The closed loop written plainly, one object call per period: the readable loop.

:func:`run_reference` is slow (a Python loop) and exists to be read and to run the
controller objects in the closed loop: the readable
:class:`~heavecomp.control.ahc.AHCController` or the real-time
:class:`~heavecomp.control.compiled.CompiledController`. The twin checks of the tests
hold it against the compiled engine (:mod:`heavecomp.simulation.kernel`) sample by
sample; both run the same kernels (the controller's
:func:`heavecomp.control.period.period`, the drive's :func:`heavecomp.plant.drive_period`),
so a twin check catches a loop or a state kept wrongly, not an error in a kernel. Both
implement the same loop:

1. t < t_on: compensation off, winch braked at the holding equilibrium; the
   controller only collects MRU samples (the AR model's training data).
2. t = t_on: the controller engages (AR trained, PID preset: no bump).
3. each period: the controller turns the MRU sample and the winch encoders into
   a spool command; the command reaches the drive after the dead time; the
   drive (:func:`heavecomp.plant.drive_period`: orifice valve or linear, in
   sub-steps of at most 1 ms) is loaded by the rope tension m (g + a_P); relief
   valves cap |p_L|, and a hard end stop at the stroke limit backs up the
   controller's stroke guard (both at every sub-step).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from heavecomp.plant import DriveLoop, drive_period
from heavecomp.simulation.setup import FAULT, OPERATOR_LIMITED, RunSetup, Traces

if TYPE_CHECKING:
    from heavecomp.control.ahc import AHCController
    from heavecomp.control.compiled import CompiledController

    Controller = AHCController | CompiledController

__all__ = ["run_reference"]


def run_reference(setup: RunSetup, ctrl: Controller | None = None) -> Traces:
    """Run ``setup`` one controller call per period and return full traces.

    Parameters
    ----------
    setup : RunSetup
        The run.
    ctrl : AHCController or CompiledController or None
        The controller to drive (default: a fresh readable
        :class:`~heavecomp.control.ahc.AHCController`); the compiled one
        (:meth:`RunSetup.new_compiled_controller`) checks the real-time object.
    """
    sc, plant, m = setup.scenario, setup.plant, setup.motion
    ctrl = setup.new_controller() if ctrl is None else ctrl
    n, k_on = setup.n, setup.k_on
    w = plant.winch
    pp, lin = plant.params(), plant.linear_stack
    x = plant.x_hold
    ring, ip = np.full(plant.dead_time.whole + 1, w.hold_spool), 0  # the loop's dead time
    loop = DriveLoop(sc.system.dt, plant.dead_time.delay, sc.t_on, 0.0)
    r_eff = w.effective_radius
    tr = Traces.empty(n, sc.system.dt)
    op_speed, op_limited = sc.operator_speed, False
    for k in range(n):
        t = k * sc.system.dt
        y, v = r_eff * x[2], r_eff * x[3]
        tr.y[k], tr.v[k], tr.p[k] = y, v, x[1]
        tr.p_peak[k], tr.v_peak[k] = abs(x[1]), abs(v)
        if k < k_on:
            ctrl.observe(m.z_meas[k])
            tr.u[k] = w.hold_spool
            continue
        if k == k_on:
            # operator priority, decided on the training window alone
            op_speed, op_limited = setup.operator_limit(m.z_meas[:k_on])
            loop = loop.with_speed(op_speed)
            ctrl.engage(t, w.hold_spool)  # bumpless: from the command in the valve
        if k == setup.k_off:
            ctrl.disengage(t)
        op_y, op_v = setup.operator(t, op_speed)
        u = ctrl.step(t, m.z_meas[k], y, v, op_y, op_v, (m.preview_z[k], m.preview_vz[k]))
        tr.u[k] = u
        tr.flags[k] = (ctrl.limit_flags | (FAULT if ctrl.fault else 0)
                       | (OPERATOR_LIMITED if op_limited else 0))
        if k == n - 1:
            break
        # the drive: u through the dead time, the load of both ends' acceleration, the
        # operator's travel as delivered (tau late; the end stop is relative to it)
        flags, ip = drive_period(pp, lin, x, ring, ip, loop, t, u, m.az[k], m.az[k + 1])
        tr.flags[k] |= flags
        tr.p_peak[k] = max(x[5], tr.p_peak[k])
        tr.v_peak[k] = max(r_eff * x[6], tr.v_peak[k])
    ar = getattr(ctrl, "ar", None) or getattr(getattr(ctrl, "_py", None), "ar", None)
    tr.ar_order = ar.order if ar is not None else 0
    tr.operator_speed = op_speed
    return tr
