"""Stability and stability margins of the PID (+ Smith predictor) loop, in discrete time.

The whole linearised loop (drive, its dead-time shift register, the Smith
predictor's two model copies and their shift register, the PID's integral and
filtered-derivative states) is one linear map s[k+1] = M s[k]. It is stable
when the spectral radius of M is below 1. Classical Nyquist margins are
awkward for a Smith predictor (its open loop can have unstable poles), so the
margins reported are the ones an engineer asks of a commissioned loop:

- gain margin: by how much the true drive's gain can grow (or shrink) before
  the loop goes unstable (factors > 1 and < 1);
- delay margin: how much extra dead time the true loop tolerates [s].

The controller keeps its internal model; only the true plant is perturbed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heavecomp.control.pid import PIDGains
from heavecomp.plant import DiscreteDrive

__all__ = ["Margins", "closed_loop_matrix", "spectral_radius", "loop_margins"]


def _split(
    drive: DiscreteDrive, gain: float = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """(Phi, G1, G2, m): x[k+1] = Phi x + G1 u[k-m-1] + G2 u[k-m] for the spool input."""
    phi = drive.phi_b @ drive.phi_a
    g1 = gain * (drive.phi_b @ drive.gam_a[:, 0])
    g2 = gain * drive.gam_b[:, 0]
    return phi, g1, g2, drive.dead_time.whole


def closed_loop_matrix(
    plant: DiscreteDrive,
    gains: PIDGains,
    speed: bool,
    model: DiscreteDrive | None = None,
    smith: bool = True,
    plant_gain: float = 1.0,
    extra_delay: int = 0,
) -> np.ndarray:
    """The map M of the linearised closed loop (reference 0, no load disturbance).

    Parameters
    ----------
    plant : DiscreteDrive
        True drive with its dead time.
    gains : PIDGains
        Controller gains.
    speed : bool
        Speed loop (True) or displacement loop (False).
    model : DiscreteDrive or None
        Smith predictor's internal model (default: ``plant``).
    smith : bool
        Whether the Smith predictor closes the loop.
    plant_gain : float
        Multiplier on the true drive's input gain.
    extra_delay : int
        Extra whole samples of dead time in the true loop.
    """
    model = plant if model is None else model
    keep = [0, 1, 3] if speed else [0, 1, 2, 3]  # theta is unobservable in the speed loop
    mk = [0, 1, 3]  # model copies without theta: the copies' common drift is unobservable
    pphi, pg1, pg2, pm = _split(plant, plant_gain)
    pm += extra_delay
    p_phi, p_g1, p_g2 = pphi[np.ix_(keep, keep)], pg1[keep], pg2[keep]
    mphi, mg1, mg2, mm = _split(model)
    fg = mg1 + mg2  # the undelayed copy: whole step with the current command
    c = (plant.c_vel if speed else plant.c_pos)[keep]
    r_m = model.winch.effective_radius
    has_i = math.isfinite(gains.ti)
    tf = gains.td / gains.n_filter
    a_d = tf / (tf + plant.dt) if gains.td > 0 else 0.0
    b_d = gains.td / (tf + plant.dt) if gains.td > 0 else 0.0
    ns = 3 if smith else 0
    # layout: x | u[k-1..k-pm-1] | xf | xs | dtheta | u[k-1..k-mm-1] | I | D | e_prev
    sizes = [
        len(keep), pm + 1, ns, ns, 1 if smith and not speed else 0, mm + 1 if smith else 0,
        1 if has_i else 0, 1, 1,
    ]
    offs = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    n = int(offs[-1])

    def step(s: np.ndarray) -> np.ndarray:
        """The loop's update applied to every column of ``s`` (each column a state)."""
        x, hp, xf, xs, dth, hm, i_, d_, ep = (s[offs[j] : offs[j + 1]] for j in range(9))
        f = c @ x
        if smith:  # Smith correction G u - G e^{-tau s} u
            f = f + (r_m * (xf[2] - xs[2]) if speed else r_m * dth[0])
        e = -f
        d_new = a_d * d_[0] + b_d * (e - ep[0])
        i_new = (i_[0] + gains.kp * plant.dt / gains.ti * e) if has_i else 0.0 * e
        u = gains.kp * (e + d_new) + i_new
        hp_full = np.vstack([u, hp])  # u[k], u[k-1], ..., u[k-pm-1]
        out = np.empty_like(s)
        out[offs[0] : offs[1]] = (
            p_phi @ x + np.outer(p_g1, hp_full[pm + 1]) + np.outer(p_g2, hp_full[pm])
        )
        out[offs[1] : offs[2]] = hp_full[: pm + 1]
        if smith:
            hm_full = np.vstack([u, hm])
            u_a, u_b = hm_full[mm + 1], hm_full[mm]
            sub = mphi[np.ix_(mk, mk)]
            out[offs[2] : offs[3]] = sub @ xf + np.outer(fg[mk], u)
            out[offs[3] : offs[4]] = sub @ xs + np.outer(mg1[mk], u_a) + np.outer(mg2[mk], u_b)
            if not speed:
                out[offs[4]] = (
                    dth[0] + mphi[2, mk] @ (xf - xs) + fg[2] * u - mg1[2] * u_a - mg2[2] * u_b
                )
            out[offs[5] : offs[6]] = hm_full[: mm + 1]
        if has_i:
            out[offs[6]] = i_new
        out[offs[7]] = d_new
        out[offs[8]] = e
        return out

    m = step(np.eye(n))
    # similarity scaling of the pressure states (Pa ~ 1e7) for a well-conditioned eigensolve
    scale = np.ones(n)
    scale[offs[0] + 1] = 1e-7
    if smith:
        scale[offs[2] + 1] = scale[offs[3] + 1] = 1e-7
    return m * scale[:, None] / scale[None, :]


def spectral_radius(m: np.ndarray) -> float:
    """Largest |eigenvalue| of ``m``, leaving out eigenvalues at exactly z = 1.

    With the integrating drive in displacement mode, a Smith predictor carries a
    mode at z = 1 that neither the command nor the output excites: the plant's
    offset balanced by the model copies' difference (a constant Smith
    correction). It is bounded and never excited from rest, so it is left out;
    any other eigenvalue on or outside the unit circle counts.
    """
    lam = np.linalg.eigvals(m)
    lam = lam[np.abs(lam - 1.0) > 1e-7]
    return float(np.max(np.abs(lam))) if lam.size else 0.0


@dataclass(frozen=True)
class Margins:
    """Stability of a loop and how far it is from instability.

    Attributes
    ----------
    spectral_radius : float
        Of the closed-loop map; < 1 is stable.
    gain_up : float
        Largest factor on the true drive's gain that keeps the loop stable (capped at 10).
    gain_down : float
        Smallest such factor (floored at 0.01).
    delay_margin : float
        Extra dead time the loop tolerates [s] (capped at 2 s).
    """

    spectral_radius: float
    gain_up: float
    gain_down: float
    delay_margin: float

    @property
    def stable(self) -> bool:
        """True if the nominal loop is stable."""
        return self.spectral_radius < 1.0

    @property
    def gain_margin_db(self) -> float:
        """Upward gain margin [dB]."""
        return 20.0 * math.log10(self.gain_up)


def loop_margins(
    plant: DiscreteDrive,
    gains: PIDGains,
    speed: bool,
    model: DiscreteDrive | None = None,
    smith: bool = True,
) -> Margins:
    """Stability, gain margins (up and down) and delay margin of the loop.

    Bisection on the spectral radius of :func:`closed_loop_matrix`.
    """

    def rho(gain: float = 1.0, extra: int = 0) -> float:
        m = closed_loop_matrix(plant, gains, speed, model, smith, gain, extra)
        return spectral_radius(m)

    r0 = rho()
    if r0 >= 1.0:
        return Margins(r0, 1.0, 1.0, 0.0)

    up = _log_bisect(rho, 10.0)
    down = _log_bisect(rho, 0.01)
    extra = 0
    max_extra = int(round(2.0 / plant.dt))
    step = 1
    while extra + step <= max_extra and rho(1.0, extra + step) < 1.0:
        extra += step
        step *= 2
    while step > 1:  # refine the last doubling
        step //= 2
        if extra + step <= max_extra and rho(1.0, extra + step) < 1.0:
            extra += step
    return Margins(r0, up, down, extra * plant.dt)


def _log_bisect(rho, limit: float) -> float:
    """Gain factor between 1 (stable) and ``limit`` where the loop turns unstable.

    Returns ``limit`` if the loop is still stable there; 12 halvings of the log
    interval give a resolution of 0.06 % on [1, 10].
    """
    if rho(limit) < 1.0:
        return limit
    lo, hi = 1.0, limit
    for _ in range(12):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if rho(mid) < 1.0 else (lo, mid)
    return lo


def model_errors(plant: DiscreteDrive, spread: float) -> dict[str, DiscreteDrive]:
    """Internal models that are wrong by ``spread`` (0.3: +-30 %) one way at a time.

    Dead time tau, hydraulic natural frequency omega_h (through the bulk
    modulus, omega_h ~ sqrt(beta_e)) and valve flow gain, each scaled by
    1 - spread and 1 + spread.
    """
    from dataclasses import replace

    from heavecomp.delay import DeadTime

    w, tau, dt = plant.winch, plant.dead_time.delay, plant.dt
    out: dict[str, DiscreteDrive] = {}
    for sign, tag in ((-1.0, "-"), (1.0, "+")):
        f = 1.0 + sign * spread
        out[f"tau {tag}{spread:.0%}"] = DiscreteDrive.build(w, DeadTime(tau * f, dt))
        out[f"omega_h {tag}{spread:.0%}"] = DiscreteDrive.build(
            replace(w, bulk_modulus=w.bulk_modulus * f**2), plant.dead_time
        )
        out[f"gain {tag}{spread:.0%}"] = DiscreteDrive.build(
            replace(w, flow_gain_scale=w.flow_gain_scale * f), plant.dead_time
        )
    return out


def robust_gains(
    plant: DiscreteDrive,
    gains: PIDGains,
    speed: bool,
    spread: float = 0.4,
) -> tuple[PIDGains, float, float]:
    """Detune ``gains`` for the Smith loop that is most robust to model errors of ``spread``.

    K_P and the integral gain K_P/T_I are scaled together by alpha (T_I, T_D
    kept), alpha = 0.85^k, k = 0, 2, .., 30. For each alpha the loop is evaluated with
    the nominal model and every model of :func:`model_errors`; the alpha whose
    *worst* closed-loop decay rate sigma = -ln(rho) / T_s is largest wins. With
    feedforward of the predicted motion the feedback only mops up residuals, so
    a detuned loop costs little accuracy and buys stability.

    Returns
    -------
    gains : PIDGains
        The detuned gains.
    alpha : float
        The factor applied [-].
    sigma : float
        Worst-case decay rate over the model set [1/s]; > 0: stable for all of
        them, <= 0: no detuning on the grid is (the least unstable is returned).

    Notes
    -----
    Cost: 16 alphas x 7 models = 112 dense eigenvalue problems of size ~2 (m + 1) + 14
    (m the dead time in samples; both delay lines are states, and the model's differs
    from the plant's when tau is perturbed). Measured (AMD EPYC, one BLAS thread, dt =
    0.01 s) per problem: 0.005 / 0.025 / 0.11 / 0.43 / 1.0 s at tau = 0.5 / 1 / 2 / 3 /
    5 s, i.e. 0.5 / 2.8 / 12 / 48 / 112 s per call: growth ~ tau^2.3, not linear
    (issue 11). :func:`heavecomp.simulation.setup.robust_tuning` calls this for up to 5
    spreads, once per dead time, and caches the result on disk.
    """
    from dataclasses import replace

    models = [plant, *model_errors(plant, spread).values()]
    best = (-math.inf, 1.0)
    for k in range(0, 31, 2):
        alpha = 0.85**k
        g = replace(gains, kp=gains.kp * alpha)
        rho = max(spectral_radius(closed_loop_matrix(plant, g, speed, m)) for m in models)
        sigma = -math.log(rho) / plant.dt if rho > 0 else math.inf
        if sigma > best[0]:
            best = (sigma, alpha)
    sigma, alpha = best  # sigma <= 0: no alpha is stable for every model; the least bad
    return replace(gains, kp=gains.kp * alpha), alpha, sigma
