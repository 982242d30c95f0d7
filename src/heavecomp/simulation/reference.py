"""The closed loop written plainly, one object call per period: the readable reference.

:func:`run_reference` is slow (pure Python) and exists to be read and to check
the compiled engine (:mod:`heavecomp.simulation.kernel`) against, sample by
sample. Both implement the same loop:

1. t < t_on: compensation off, winch braked at the holding equilibrium; the
   controller only collects MRU samples (the AR model's training data).
2. t = t_on: the controller engages (AR trained, PID preset: no bump).
3. each period: the controller turns the MRU sample and the winch encoders into
   a spool command; the command reaches the drive after the dead time; the
   drive is stepped exactly (zero-order hold), loaded by the rope tension
   m (g + a_P); relief valves cap |p_L| at the supply pressure, and a hard end
   stop at the stroke limit backs up the controller's stroke guard (both applied
   at the step boundaries).
"""

from __future__ import annotations

import numpy as np

from heavecomp.delay import DelayLine
from heavecomp.hydraulics import GRAVITY
from heavecomp.simulation.setup import RunSetup, Traces

__all__ = ["run_reference"]


def run_reference(setup: RunSetup) -> Traces:
    """Run ``setup`` with :class:`AHCController` objects and return full traces."""
    sc, drive, m = setup.scenario, setup.drive, setup.motion
    ctrl = setup.new_controller()
    n, k_on = setup.n, setup.k_on
    x = drive.x_hold.copy()
    line = DelayLine(drive.dead_time, initial=drive.winch.hold_spool)
    r_eff, stroke = drive.winch.effective_radius, drive.winch.spec.stroke
    p_max = drive.winch.supply_pressure
    tr = Traces.empty(n, sc.dt)
    for k in range(n):
        t = k * sc.dt
        y, v = drive.output(x, False), drive.output(x, True)
        tr.y[k], tr.v[k], tr.p[k] = y, v, x[1]
        if k < k_on:
            ctrl.observe(m.z_meas[k])
            tr.u[k] = drive.winch.hold_spool
            continue
        if k == k_on:
            ctrl.engage(t, drive.winch.hold_spool)  # bumpless: from the command in the valve
        if k == setup.k_off:
            ctrl.disengage(t)
        op_y, op_v = setup.operator(t)
        u = ctrl.step(t, m.z_meas[k], y, v, op_y, op_v, (m.preview_z[k], m.preview_vz[k]))
        tr.u[k], tr.limited[k] = u, ctrl.limited
        if k == n - 1:
            break
        first, second = line.push(u)
        accel = GRAVITY + 0.5 * (m.az[k] + m.az[k + 1])
        x = drive.step(x, first, second, accel)
        # relief valves: |p_L| never above the supply pressure
        x[1] = min(max(x[1], -p_max), p_max)
        # hard end stop at the stroke limit (relative to the operator's travel)
        op_next = setup.operator(t + sc.dt - drive.dead_time.delay)[0]  # as delivered
        y_c = r_eff * x[2] - op_next
        if abs(y_c) > stroke:
            x[2] = (np.sign(y_c) * stroke + op_next) / r_eff
            if x[3] * np.sign(y_c) > 0.0:
                x[3] = 0.0
    tr.ar_order = ctrl.ar.order if ctrl.ar is not None else 0
    return tr
