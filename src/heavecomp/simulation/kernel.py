"""The compiled engine: the loop of :mod:`heavecomp.simulation.reference` in one numba function.

Same controller, drive, dead time and order of operations as the readable
reference, with every object flattened into preallocated float arrays; a test
checks the two against each other sample by sample. The AR updates call the
same compiled kernels as :class:`heavecomp.predict.RecursiveAR`.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from heavecomp.control.ahc import GAIN_BOUNDS, GAIN_GATE, GAIN_MEMORY, GAIN_PRIOR
from heavecomp.hydraulics import GRAVITY
from heavecomp.predict._kernels import ar_forecast, rls_update
from heavecomp.simulation.setup import RunSetup, Traces

__all__ = ["run_fast"]

REF_MEASURED, REF_AR, REF_ORACLE, REF_KALMAN = 0, 1, 2, 3
_REF_CODE = {
    "measured": REF_MEASURED, "ar": REF_AR, "oracle": REF_ORACLE,
    "kalman": REF_KALMAN, "optimal": REF_ORACLE,  # optimal: Wiener forecasts as preview
}


@numba.njit(cache=True)
def _mv(phi, gam, x, u, d, out):
    """out = phi @ x + gam @ [u, d] for 4 states."""
    for i in range(4):
        s = gam[i, 0] * u + gam[i, 1] * d
        for j in range(4):
            s += phi[i, j] * x[j]
        out[i] = s


@numba.njit(cache=True)
def _step2(phi_a, gam_a, phi_b, gam_b, x, u1, u2, d, tmp):
    """Split zero-order-hold step: u1 over the first part, u2 over the rest (in place)."""
    _mv(phi_a, gam_a, x, u1, d, tmp)
    _mv(phi_b, gam_b, tmp, u2, d, x)


@numba.njit(cache=True)
def _smooth(s):
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


@numba.njit(cache=True)
def _interp(f, h):
    h = min(max(h, 0.0), f.shape[0] - 1.000001)
    j = int(h)
    w = h - j
    return (1.0 - w) * f[j] + w * f[j + 1]


@numba.njit(cache=True)
def _loop(
    zm, az, pz, pv,  # MRU, true accel, oracle preview (arrays, length n)
    k_on, k_off, dt, speed, smith, ref, ff,  # timeline and configuration
    op_speed, t_on, tau,
    plant, model, fast,  # (4, 4, 4) stacks: phi_a, gam_a(pad), phi_b, gam_b(pad)
    m_plant, m_model, x_hold, xm_hold, c_pos, c_vel, cm_pos, cm_vel, u_plant,
    u_hold, u_min, u_max, stroke, margin, vgain, p_max, r_eff, ramp,
    kp, ti, td, nf,  # PID
    db, da,  # differentiator biquad
    a, P, hist, lam, dec, k_blk0, acc0, t_last0, fc, horizon,  # AR (p = a.size; 0: none)
    use_kf, prefilter,
    adapt, g_lam, g_prior, g_gate, g_lo, g_hi,  # online gain-ratio estimate
    kf_phi, kf_gain, kf_c, kf_x, kf_rowp, kf_rowv,  # Kalman predictor (unused: size 1)
    y_out, v_out, u_out, p_out, lim_out,
):
    n = zm.shape[0]
    x = x_hold.copy()
    xf = xm_hold.copy()  # Smith model copies start at the model's equilibrium
    xs = xm_hold.copy()
    tmp = np.empty(4)
    lp = np.full(m_plant + 1, u_plant)  # plant delay ring, filled with the true hold spool
    lm = np.full(m_model + 1, u_plant)  # model delay ring: from the command in the valve
    ip = 0
    im = 0
    integ = u_plant  # bumpless transfer: the PID starts from the command in the valve
    deriv = 0.0
    e_prev = 0.0
    have_prev = False
    x1 = 0.0
    x2 = 0.0
    y1 = 0.0
    y2 = 0.0
    acc = acc0
    t_last = t_last0
    ratio = 1.0
    g_num = 0.0
    g_den = 0.0
    p = a.shape[0]
    w_off = _smooth((k_off * dt - t_on) / ramp)
    for k in range(n):
        t = k * dt
        y = c_pos[2] * x[2]
        v = c_vel[3] * x[3]
        y_out[k] = y
        v_out[k] = v
        p_out[k] = x[1]
        # --- measurement: differentiator and AR data acquisition, every sample
        zk = zm[k]
        v_est = db[0] * zk + db[1] * x1 + db[2] * x2 - da[1] * y1 - da[2] * y2
        x2 = x1
        x1 = zk
        y2 = y1
        y1 = v_est
        if use_kf and k >= k_on:  # steady-state Kalman filter on every MRU sample
            nk = kf_x.shape[0]
            kf_tmp = np.empty(nk)
            innov = zk
            for i in range(nk):
                acc_i = 0.0
                for j in range(nk):
                    acc_i += kf_phi[i, j] * kf_x[j]
                kf_tmp[i] = acc_i
                innov -= kf_c[i] * acc_i
            if math.isfinite(innov):
                for i in range(nk):
                    kf_x[i] = kf_tmp[i] + kf_gain[i] * innov
            else:
                for i in range(nk):
                    kf_x[i] = kf_tmp[i]
        if p > 0 and k >= k_blk0:
            if prefilter:  # the AR sees the Kalman-filtered motion
                zf = 0.0
                for i in range(kf_x.shape[0]):
                    zf += kf_c[i] * kf_x[i]
                acc += zf
            else:
                acc += zk
            if k % dec == dec - 1:
                value = acc / dec
                acc = 0.0
                t_last = (k - 0.5 * (dec - 1)) * dt
                rls_update(a, P, hist, value, lam)
                fc[0] = value
                ar_forecast(a, hist, fc.shape[0] - 1, fc[1:])
        if k < k_on:
            u_out[k] = u_plant
            continue
        # --- controller
        if op_speed != 0.0:
            op_y = op_speed * (t - t_on)
        else:
            op_y = 0.0
        if ref == 0:
            r_pos = zk
            r_vel = v_est
        elif ref == 1:
            hh = (t + horizon - t_last) / (dt * dec)
            r_pos = _interp(fc, hh)
            r_vel = (_interp(fc, hh + 0.5) - _interp(fc, hh - 0.5)) / (dt * dec)
        elif ref == 3:
            r_pos = 0.0
            r_vel = 0.0
            for i in range(kf_x.shape[0]):
                r_pos += kf_rowp[i] * kf_x[i]
                r_vel += kf_rowv[i] * kf_x[i]
        else:
            r_pos = pz[k]
            r_vel = pv[k]
        w = _smooth((t - t_on) / ramp)
        if k >= k_off:  # fading out from the weight reached at t_off
            w = w_off * (1.0 - _smooth((t - k_off * dt) / ramp))
        if adapt:  # EWLS gain ratio: measured hook speed on the delayed model's speed
            phi = cm_vel[3] * xs[3]
            if abs(phi) > g_gate:
                g_num = g_lam * g_num + phi * v
                g_den = g_lam * g_den + phi * phi
            ratio = min(max((g_num + g_prior) / (g_den + g_prior), g_lo), g_hi)
        if speed:
            r = w * r_vel + op_speed
            f = v
        else:
            r = w * r_pos + op_y
            f = y
        corr_pos = ratio * (cm_pos[2] * (xf[2] - xs[2]))
        if smith:
            if speed:
                f += ratio * (cm_vel[3] * (xf[3] - xs[3]))
            else:
                f += corr_pos
        u_ff = w * r_vel / (vgain * ratio) if ff else 0.0
        e = r - f
        if td > 0.0 and have_prev:
            tf = td / nf
            deriv = (tf * deriv + td * (e - e_prev)) / (tf + dt)
        e_prev = e
        have_prev = True
        integ_new = integ
        if ti < 1e300:
            integ_new += kp * dt / ti * e
        u = kp * (e + deriv) + integ_new + u_ff
        if (u > u_max and e > 0.0) or (u < u_min and e < 0.0):
            u = kp * (e + deriv) + integ + u_ff
        else:
            integ = integ_new
        u = min(max(u, u_min), u_max)
        # stroke guard on the model-predicted displacement
        y_pred = y + corr_pos - op_y
        room_out = min(max((stroke - y_pred) / margin, 0.0), 1.0)
        room_in = min(max((stroke + y_pred) / margin, 0.0), 1.0)
        hi = u_hold + (u_max - u_hold) * room_out
        lo = u_hold - (u_hold - u_min) * room_in
        lim_out[k] = u >= hi or u <= lo
        u = min(max(u, lo), hi)
        if not math.isfinite(u):
            u = u_hold
        u_out[k] = u
        # Smith model copies: undelayed and delayed by the model's dead time
        _mv(fast[0], fast[1], xf, u, GRAVITY, tmp)
        xf[:] = tmp
        u1 = lm[im]  # ring holds u[k-m-1] .. u[k-1]; im points at the oldest
        lm[im] = u
        im = (im + 1) % (m_model + 1)
        _step2(model[0], model[1], model[2], model[3], xs, u1, lm[im], GRAVITY, tmp)
        if k == n - 1:
            break
        # plant with the loop dead time
        u1 = lp[ip]
        lp[ip] = u
        ip = (ip + 1) % (m_plant + 1)
        _step2(plant[0], plant[1], plant[2], plant[3], x, u1, lp[ip],
               GRAVITY + 0.5 * (az[k] + az[k + 1]), tmp)
        x[1] = min(max(x[1], -p_max), p_max)
        # the operator's travel as delivered: his command reaches the winch tau later
        op_next = op_speed * max(t + dt - t_on - tau, 0.0) if op_speed != 0.0 else 0.0
        y_c = r_eff * x[2] - op_next
        if abs(y_c) > stroke:
            sgn = 1.0 if y_c > 0.0 else -1.0
            x[2] = (sgn * stroke + op_next) / r_eff
            if x[3] * sgn > 0.0:
                x[3] = 0.0



def _stack(drive) -> np.ndarray:
    """(4, 4, 4) array: phi_a, gam_a (padded to 4 columns), phi_b, gam_b (padded)."""
    out = np.zeros((4, 4, 4))
    out[0] = drive.phi_a
    out[1][:, :2] = drive.gam_a
    out[2] = drive.phi_b
    out[3][:, :2] = drive.gam_b
    return out


def run_fast(setup: RunSetup) -> Traces:
    """Run ``setup`` on the compiled engine and return full traces."""
    sc, drive, model, m = setup.scenario, setup.drive, setup.model, setup.motion
    cfg, g = setup.config, setup.gains
    ctrl = setup.new_controller()  # parameters only (limits, differentiator, horizon)
    n, k_on = setup.n, setup.k_on
    fast = np.zeros((4, 4, 4))
    fast[0] = model.phi_b @ model.phi_a
    fast[1][:, :2] = model.phi_b @ model.gam_a + model.gam_b
    a = np.zeros(0)
    P = np.zeros((0, 0))
    hist = np.zeros(0)
    lam, dec, t_last0, k_blk0, acc0 = 1.0, 1, 0.0, 0, 0.0
    fc = np.zeros(2)
    order = 0
    if cfg.uses_kalman:
        ctrl.preload(m.z_meas[:k_on])  # what the controller sees before compensation starts
        ctrl.engage(k_on * sc.dt, drive.winch.hold_spool)  # fits, warms up, trains the AR
    if cfg.reference == "ar" and cfg.prefilter:
        arp = ctrl.ar
        rar = arp.model
        order = rar.order
        a, P, hist = rar.coefficients, rar.covariance, rar.history
        lam, dec, t_last0 = arp.forgetting, arp.decimation, arp.t_last
        k_blk0, acc0 = k_on, arp.block_sum  # the AR block in progress continues in the loop
        fc = arp.forecasts.copy()
    elif cfg.reference == "ar":
        arp = ctrl.ar
        d = arp.decimation
        k_blk0 = (k_on // d) * d
        for k in range(k_blk0):  # the data acquisition before compensation starts
            arp.collect(k, float(m.z_meas[k]))
        arp.train()
        rar = arp.model
        order = rar.order
        a, P, hist = rar.coefficients, rar.covariance, rar.history
        lam, dec, t_last0 = arp.forgetting, d, arp.t_last
        fc = arp.forecasts.copy()
    one = np.zeros(1)
    kf = (np.zeros((1, 1)), one, one, one.copy(), one, one)
    if cfg.uses_kalman:
        kp_ = ctrl.kalman
        row_p, row_v = kp_.predictor.preview_rows(ctrl.horizon)
        pr = kp_.predictor
        kf = (pr.phi, pr.gain, pr.c, kp_.state, row_p, row_v)
        kf = tuple(np.ascontiguousarray(v, dtype=float) for v in kf)
    tr = Traces.empty(n, sc.dt)
    lim = np.zeros(n, dtype=np.bool_)
    _loop(
        np.ascontiguousarray(m.z_meas), np.ascontiguousarray(m.az),
        np.ascontiguousarray(m.preview_z), np.ascontiguousarray(m.preview_vz),
        k_on, setup.k_off, sc.dt, sc.speed_mode, cfg.smith, _REF_CODE[cfg.reference],
        cfg.feedforward,
        sc.operator_speed, sc.t_on, drive.dead_time.delay,
        _stack(drive), _stack(model), fast,
        drive.dead_time.whole, model.dead_time.whole, drive.x_hold.copy(), model.x_hold.copy(),
        drive.c_pos.copy(), drive.c_vel.copy(), model.c_pos.copy(), model.c_vel.copy(),
        drive.winch.hold_spool,
        ctrl.u_hold, ctrl.u_min, ctrl.u_max, ctrl.stroke, ctrl.stroke_margin, ctrl.velocity_gain,
        drive.winch.supply_pressure, drive.winch.effective_radius, ctrl.ramp,
        g.kp, g.ti if math.isfinite(g.ti) else 1e301, g.td, g.n_filter,
        ctrl.differentiator.b, ctrl.differentiator.a,
        a, P, hist, lam, dec, k_blk0, acc0, t_last0, fc, ctrl.horizon,
        cfg.uses_kalman, cfg.prefilter,
        cfg.adapt_gain, math.exp(-sc.dt / GAIN_MEMORY), GAIN_PRIOR, GAIN_GATE, *GAIN_BOUNDS,
        *kf,
        tr.y, tr.v, tr.u, tr.p, lim,
    )
    tr.limited = lim
    tr.ar_order = order
    return tr
