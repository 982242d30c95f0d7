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

M has ~2 (m + 1) + 14 states (m the dead time in samples): both delay lines are
shift registers. :func:`spectral_radius` of :func:`closed_loop_matrix` is the dense
reference (O(m^3)); :func:`loop_radius`, the margins and the robust design use the
structured method instead (:class:`LoopCore`): the characteristic equation of the
~13-state core with the delay lines as powers z^-m, its roots outside a circle
counted by the argument principle, the largest polished by Newton's method (O(m)
per count).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np
import scipy.linalg

from heavecomp.control.pid import PIDGains
from heavecomp.plant import DiscreteDrive

__all__ = ["Margins", "LoopCore", "closed_loop_matrix", "loop_core", "loop_radius",
           "spectral_radius", "loop_margins", "model_errors", "robust_gains"]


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
    lay = _layout(plant, gains, speed, model, smith, plant_gain, extra_delay)
    m = lay.step(np.eye(lay.size))
    return m * lay.scale[:, None] / lay.scale[None, :]


class _Layout(NamedTuple):
    """The loop's update ``step`` (applied to every column of its argument), the block
    offsets of its state (x | u[k-1..k-pm-1] | xf | xs | dtheta | u[k-1..k-mm-1] | I | D |
    e_prev), the similarity ``scale`` of the state, and the two delay lines' lengths - 1."""

    step: Callable[[np.ndarray], np.ndarray]
    offs: np.ndarray
    scale: np.ndarray
    pm: int
    mm: int

    @property
    def size(self) -> int:
        """Number of states of the loop [-]."""
        return int(self.offs[-1])


def _layout(
    plant: DiscreteDrive,
    gains: PIDGains,
    speed: bool,
    model: DiscreteDrive | None,
    smith: bool,
    plant_gain: float,
    extra_delay: int,
) -> _Layout:
    """The loop of :func:`closed_loop_matrix` as an update function and its state layout."""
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

    # similarity scaling of the pressure states (Pa ~ 1e7) for a well-conditioned eigensolve
    scale = np.ones(n)
    scale[offs[0] + 1] = 1e-7
    if smith:
        scale[offs[2] + 1] = scale[offs[3] + 1] = 1e-7
    return _Layout(step, offs, scale, pm, mm if smith else -1)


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


class LoopCore(NamedTuple):
    """The loop of :func:`closed_loop_matrix` cut open at its two delay lines.

    The state of M is a core s (drive, model copies, dtheta, PID: ~13 states) and two
    shift registers holding the last pm + 1 and mm + 1 commands u = k s. An
    eigenvector of M with eigenvalue z holds u z^-j in the slot of u[k-j], so (Schur
    complement of the nilpotent registers, then the matrix determinant lemma)::

        det(zI - M) = P(z) (z - 1)^q z^L det(zI - A - b(z) k),  b(z) = sum_j B[:, j] z^-e_j
                    = P(z) (z - 1)^q z^L det(zI - A) (1 - k (zI - A)^-1 b(z)),

    L = pm + mm + 2, P(z) = prod(z - poles), A the core's map with the registers cut: the form
    a(z) z^m + b(z) (+ the model's delay) of a delay loop, evaluated by small solves.

    Three sets of modes are taken out exactly (:attr:`poles`, q and :attr:`perfect`):

    - z = 1, displacement mode with the Smith predictor (see :func:`spectral_radius`):
      plant angle theta, the copies' difference dtheta = -r theta / r_m, all else 0.
      In the coordinates (theta, w = r theta + r_m dtheta) it is theta's unit vector,
      which M maps to itself (to the last bit: checked in the tests), so theta's row
      and column are deleted (q = 1). The dense reference drops it by the rule
      |lambda - 1| > 1e-7 instead.
    - a perfect Smith model (the model's matrices, dead time and radius those of the
      plant, no gain or delay perturbation): the plant and its delayed model copy
      respond alike to the delayed command and enter the feedback with opposite signs,
      so k (zI - A)^-1 b(z) = 0 and det(zI - M) = z^L det(zI - A) (the dead time leaves
      the characteristic equation, Smith 1957). Computed, the cancellation leaves
      rounding ~1e-16 times z^-m, a spurious ring of roots of radius ~1e-16^(1/m); the
      dense eigensolver shows the same ring (its two registers hold the same commands:
      a nilpotent block it perturbs). So the delayed terms are dropped.

    Attributes
    ----------
    a : np.ndarray
        (nc, nc) core map, registers cut (pressure states scaled as in M).
    k : np.ndarray
        (nc,) row: the command u[k] from the core state.
    b : np.ndarray
        (nc, J) the core's columns for the register slots it reads.
    e : np.ndarray
        (J,) their delays [samples] (the slot of u[k - e]).
    poles : np.ndarray
        The model's own poles (eigenvalues of its Phi without theta), roots of
        det(zI - M) for every loop: the copies' common mode (xf = xs, all else 0) is
        mapped to itself and never seen by the feedback, which reads xf - xs. In the
        coordinates (xf - xs, xs) the xs block feeds nothing (to rounding: its
        couplings cancel to an ulp) and is taken out.
    size : int
        States of M [-].
    deflated : bool
        The z = 1 mode has been divided out (q = 1).
    perfect : bool
        Perfect model: the delayed terms are dropped (``b``, ``e`` empty).
    """

    a: np.ndarray
    k: np.ndarray
    b: np.ndarray
    e: np.ndarray
    poles: np.ndarray
    size: int
    deflated: bool
    perfect: bool


def loop_core(
    plant: DiscreteDrive,
    gains: PIDGains,
    speed: bool,
    model: DiscreteDrive | None = None,
    smith: bool = True,
    plant_gain: float = 1.0,
    extra_delay: int = 0,
) -> LoopCore:
    """The :class:`LoopCore` of the loop of :func:`closed_loop_matrix` (same arguments).

    Built from the same update function as M, applied to the core's unit vectors and
    the register slots the core reads only (O(m) work, not O(m^2)).
    """
    model = plant if model is None else model
    lay = _layout(plant, gains, speed, model, smith, plant_gain, extra_delay)
    o, n = lay.offs, lay.size
    core = np.r_[0 : o[1], o[2] : o[5], o[6] : n]
    slots = [(int(o[1]) + j, j + 1) for j in (lay.pm - 1, lay.pm) if j >= 0]
    slots += [(int(o[5]) + j, j + 1) for j in (lay.mm - 1, lay.mm) if j >= 0]
    cols = np.concatenate([core, [i for i, _ in slots]]).astype(int)
    basis = np.zeros((n, cols.size))
    basis[cols, np.arange(cols.size)] = 1.0
    out = lay.step(basis) * lay.scale[:, None] / lay.scale[cols][None, :]
    nc = core.size
    a, b, k = out[core, :nc], out[core, nc:], out[o[1], :nc].copy()  # row o[1]: slot of u[k]
    e = np.array([d for _, d in slots], dtype=np.int64)
    perfect = (smith and plant_gain == 1.0 and extra_delay == 0
               and model.dead_time == plant.dead_time
               and model.winch.effective_radius == plant.winch.effective_radius
               and all(np.array_equal(getattr(plant, f), getattr(model, f))
                       for f in ("phi_a", "gam_a", "phi_b", "gam_b")))
    if perfect:
        b, e = b[:, :0], e[:0]
    drop: list[int] = []
    poles = np.zeros(0, complex)
    if smith:  # (xf, xs) -> (delta = xf - xs, xs); the common mode xs then feeds nothing
        jf = np.arange(3) + int(o[2]) - (lay.pm + 1)  # positions in the core
        js = jf + 3
        a[jf], b[jf] = a[jf] - a[js], b[jf] - b[js]  # P A, P B
        a[:, js] += a[:, jf]  # (P A) P^-1: xf = delta + xs
        k[js] += k[jf]
        poles = np.linalg.eigvals(a[np.ix_(js, js)])  # the model's own poles
        drop += list(js)
    deflated = smith and not speed
    if deflated:  # (theta, dtheta) -> (theta, w = r theta + r_m dtheta), then drop theta
        it, iw = 2, int(o[4]) - (lay.pm + 1)  # positions in the core: x[2], dtheta
        rp, rm = plant.winch.effective_radius, model.winch.effective_radius
        a[iw], b[iw] = rp * a[it] + rm * a[iw], rp * b[it] + rm * b[iw]  # P A, P B
        a[:, it] -= (rp / rm) * a[:, iw]  # (P A) P^-1
        a[:, iw] /= rm
        k[it] -= (rp / rm) * k[iw]
        k[iw] /= rm
        drop.append(it)
    keep = np.delete(np.arange(nc), drop)
    a, b, k = a[np.ix_(keep, keep)], b[keep], k[keep]
    return LoopCore(np.ascontiguousarray(a), np.ascontiguousarray(k), np.ascontiguousarray(b),
                    e, poles, n, deflated, perfect)


@numba.njit(cache=True, error_model="numpy")
def _chi_log(t, kh, bh, e, r, th, out_u, out_g):  # pragma: no cover - compiled
    """chi / |chi| and z chi' / chi at z = r e^(i th), chi(z) = det(zI - A - b(z) k).

    With A = Q T Q^H (complex Schur), kh = k Q, bh = Q^H B: chi = prod(z - t_jj)
    (1 - sum_j c_j z^-e_j), c_j = kh (zI - T)^-1 bh_j, by one forward substitution for
    w = kh (zI - T)^-1 and one for w (zI - T)^-1 (the derivative). For r < 1, chi is
    scaled by r^max(e) (no overflow of z^-e); a positive constant changes neither.
    """
    nc, nj = kh.size, e.size
    logr = math.log(r)
    emax = 0.0
    for q in range(nj):
        emax = max(emax, e[q])
    s = emax * logr if r < 1.0 else 0.0
    w = np.empty(nc, np.complex128)
    v = np.empty(nc, np.complex128)
    for p in range(th.size):
        z = r * complex(math.cos(th[p]), math.sin(th[p]))
        prod = 1.0 + 0.0j
        slog = 0.0j
        for j in range(nc):
            dz = z - t[j, j]
            if dz == 0.0:  # z on an eigenvalue of A: the caller steps off the circle
                dz = complex(math.nan, math.nan)
            inv = 1.0 / dz
            acc = kh[j]
            accv = 0.0j
            for i in range(j):
                acc += w[i] * t[i, j]
                accv += v[i] * t[i, j]
            w[j] = acc * inv
            v[j] = (w[j] + accv) * inv
            prod *= dz
            slog += inv
        f = math.exp(s) + 0.0j
        fp = 0.0j
        for q in range(nj):
            c = 0.0j
            cp = 0.0j
            for i in range(nc):
                c += w[i] * bh[i, q]
                cp += v[i] * bh[i, q]
            ph = -e[q] * th[p]
            pw = math.exp(s - e[q] * logr) * complex(math.cos(ph), math.sin(ph))
            f -= c * pw  # d/dz of -c z^-e: (v bh) z^-e + e c z^-e / z
            fp += (cp + e[q] * c / z) * pw
        chi = prod * f
        out_u[p] = chi / abs(chi)
        out_g[p] = z * (slog + fp / f)


@numba.njit(cache=True, error_model="numpy")
def _winding(t, kh, bh, e, r, n_base, max_depth):  # pragma: no cover - compiled
    """(winding number of chi around |z| = r, angle of chi's fastest phase fall).

    The argument principle on the upper half circle (chi is real on the real axis:
    the lower half winds the same): the phase increments between samples, an interval
    split in two while its increment exceeds pi/4 or disagrees by more than pi/4 with
    the trapezoid of the phase velocity d arg(chi)/d theta = Re(z chi'/chi) at its ends
    (that catches a whole turn hidden between two samples). A root just outside the
    circle makes the phase fall fast at its angle: the Newton start.
    """
    nb = n_base + 1
    th = np.empty(nb)
    for k in range(nb):
        th[k] = math.pi * k / n_base
    uu = np.empty(nb, np.complex128)
    gg = np.empty(nb, np.complex128)
    _chi_log(t, kh, bh, e, r, th, uu, gg)
    vmin, tmin = np.inf, 0.0
    for k in range(nb):
        if gg[k].real < vmin:
            vmin, tmin = gg[k].real, th[k]
    cap = 2 * max_depth + 4  # depth first: at most one pending interval per level
    sa, sb, sd = np.empty(cap), np.empty(cap), np.empty(cap, np.int64)
    sua, sub = np.empty(cap, np.complex128), np.empty(cap, np.complex128)
    sva, svb = np.empty(cap), np.empty(cap)
    one_t, one_u, one_g = np.empty(1), np.empty(1, np.complex128), np.empty(1, np.complex128)
    total = 0.0
    for k in range(n_base):
        sa[0], sb[0], sua[0], sub[0] = th[k], th[k + 1], uu[k], uu[k + 1]
        sva[0], svb[0], sd[0] = gg[k].real, gg[k + 1].real, 0
        top = 1
        while top > 0:
            top -= 1
            a, b, ua, ub, d = sa[top], sb[top], sua[top], sub[top], sd[top]
            va, vb = sva[top], svb[top]
            q = ub * np.conj(ua)
            dphi = math.atan2(q.imag, q.real)
            trap = 0.5 * (b - a) * (va + vb)
            if (abs(dphi) <= 0.25 * math.pi and abs(dphi - trap) <= 0.25 * math.pi) \
                    or d >= max_depth:
                total += dphi
                continue
            m = 0.5 * (a + b)
            one_t[0] = m
            _chi_log(t, kh, bh, e, r, one_t, one_u, one_g)
            vm = one_g[0].real
            if vm < vmin:
                vmin, tmin = vm, m
            sa[top], sb[top], sua[top], sub[top] = a, m, ua, one_u[0]
            sva[top], svb[top], sd[top] = va, vm, d + 1
            sa[top + 1], sb[top + 1], sua[top + 1], sub[top + 1] = m, b, one_u[0], ub
            sva[top + 1], svb[top + 1], sd[top + 1] = vm, vb, d + 1
            top += 2
    return total / math.pi, tmin


class _Unresolved(Exception):
    """The structured count could not be resolved (a root on the circle to rounding)."""


class _Roots:
    """The roots of det(zI - M) of one loop: counted outside a circle, the largest found.

    Falls back to the dense reference where a count does not resolve (never seen on the
    project's loops; kept so that a pathological loop costs time, not a wrong answer).
    """

    def __init__(self, plant, gains, speed, model=None, smith=True, plant_gain=1.0,
                 extra_delay=0) -> None:
        self.args = (plant, gains, speed, model, smith, plant_gain, extra_delay)
        self.core = c = loop_core(*self.args)
        t, q = scipy.linalg.schur(c.a.astype(complex), output="complex")
        self.t, self.kh, self.bh = t, c.k @ q, np.ascontiguousarray(q.conj().T @ c.b)
        self.e = c.e.astype(float)
        # 2 samples per turn of z^-max(e) on the half circle, the rest by refinement
        self.n_base = 2 * (int(c.e.max(initial=0)) + c.k.size) + 64
        self._dense: float | None = None

    def dense(self) -> float:
        """The dense reference radius (:func:`spectral_radius`)."""
        if self._dense is None:
            self._dense = spectral_radius(closed_loop_matrix(*self.args))
        return self._dense

    def _core_outside(self, r: float) -> tuple[int, float]:
        """Roots of det(zI - A - b(z) k) with |z| > r [-], and the angle of the steepest
        phase fall on |z| = r [rad] (the model's :attr:`LoopCore.poles` not included).

        chi is finite at A's eigenvalues, but its evaluation is not: where one lies on the
        circle (z = 1 with the registers cut: the drive's angle, the PID's integral), the
        circle is moved out by 2e-9 (a root between the two is then counted inside).
        """
        lam = np.abs(np.diag(self.t))
        if not self.e.size:  # perfect model: the roots are A's eigenvalues
            return int(np.sum(lam > r)), 0.0
        for _ in range(4):
            if np.any(np.abs(lam - r) <= 1e-9 * r):
                r *= 1.0 + 2e-9
                continue
            wind, tmin = _winding(self.t, self.kh, self.bh, self.e, r, self.n_base, 48)
            if math.isfinite(wind) and abs(wind - round(wind)) < 1e-3:
                return self.core.k.size - int(round(wind)), tmin
            r *= 1.0 + 1e-12  # a root on the circle to rounding: step off it
        raise _Unresolved

    def exceeds(self, r: float) -> bool:
        """True if a root of det(zI - M) (the z = 1 mode left out) lies outside |z| = r."""
        if np.any(np.abs(self.core.poles) > r):
            return True
        try:
            return self._core_outside(r)[0] > 0
        except _Unresolved:
            return self.dense() > r

    def polish(self, z: complex) -> tuple[complex, bool]:
        """Newton's method on chi from ``z``: z <- z - chi/chi', chi'/chi = tr(T^-1 T'),
        T(z) = zI - A - b(z) k solved by LU (backward stable: the root to ~1e-16)."""
        c, eye = self.core, np.eye(self.core.k.size)
        done = 0
        for _ in range(40):
            zp = z ** -self.e
            if not np.all(np.isfinite(zp)):
                return z, False
            t = z * eye - c.a - np.outer(c.b @ zp, c.k)
            tp = eye + np.outer(c.b @ (self.e * zp / z), c.k)
            try:
                step = 1.0 / np.trace(np.linalg.solve(t, tp))
            except np.linalg.LinAlgError:  # T(z) singular to the last bit: z is a root
                return z, True
            except ZeroDivisionError:
                return z, False
            z -= step
            done = done + 1 if abs(step) <= 1e-13 * abs(z) else 0
            if done == 2:  # converged (quadratically: the second small step is rounding)
                return z, True
        return z, False

    def radius(self, lo: float | None = None) -> float:
        """The spectral radius of M, the z = 1 mode left out; ``lo``: a guess from below."""
        rp = float(np.max(np.abs(self.core.poles), initial=0.0))
        if not self.e.size:  # perfect model: the roots are A's eigenvalues
            return max(rp, float(np.max(np.abs(np.diag(self.t)), initial=0.0)))
        try:
            if rp > 0.0 and self._core_outside(rp)[0] == 0:
                return rp
            return max(rp, self._radius(max(lo or 0.0, rp) or None))
        except _Unresolved:
            return self.dense()

    def _radius(self, lo: float | None) -> float:
        """Bracket, bisect on log r until at most one root or one conjugate pair lies
        outside ``lo``, then Newton from the angle where chi's phase falls fastest: a
        root found outside ``lo`` is the largest (it and its conjugate are all there are)."""
        hi = 1.0 if lo is None else 1.01 * lo
        for _ in range(200):  # up to ~1e4
            if self._core_outside(hi)[0] == 0:
                break
            lo, hi = hi, 1.05 * hi
        lo = 0.95 * hi if lo is None else lo
        n_lo, t_lo = self._core_outside(lo)
        while n_lo == 0 and lo > 1e-6:
            hi, lo = lo, 0.95 * lo
            n_lo, t_lo = self._core_outside(lo)
        tried = math.inf
        while hi / lo - 1.0 > 4e-16:
            if n_lo <= 2 and hi / lo - 1.0 < 0.1 * tried:  # try Newton, again each 10x
                tried = hi / lo - 1.0
                z, ok = self.polish(math.sqrt(lo * hi) * complex(math.cos(t_lo), math.sin(t_lo)))
                real = abs(z.imag) <= 1e-9 * abs(z)
                if ok and abs(z) > lo * (1.0 + 1e-9) and real == (n_lo == 1):
                    return abs(z)
            mid = math.sqrt(lo * hi)
            n_mid, t_mid = self._core_outside(mid)
            if n_mid > 0:
                lo, n_lo, t_lo = mid, n_mid, t_mid
            else:
                hi = mid
        return math.sqrt(lo * hi)


def loop_radius(
    plant: DiscreteDrive,
    gains: PIDGains,
    speed: bool,
    model: DiscreteDrive | None = None,
    smith: bool = True,
    plant_gain: float = 1.0,
    extra_delay: int = 0,
) -> float:
    """``spectral_radius(closed_loop_matrix(...))`` by the structured method (same arguments).

    The roots of det(zI - M) (:class:`LoopCore`) outside |z| = r are counted by the
    argument principle (about 2 (m + 13) evaluations of the core per count, m the
    longest delay in samples), the count bisected on log r until one root or one
    conjugate pair is left outside, which Newton's method on the core's determinant
    then finds to ~1e-16. Agrees with the dense reference to ~1e-14 relative on the
    project's loops, except that (a) a perfect model's spurious ring of the dense
    eigensolver is absent here (:class:`LoopCore`) and (b) only the exact z = 1 mode is
    left out, not every eigenvalue within 1e-7 of 1.
    """
    return _Roots(plant, gains, speed, model, smith, plant_gain, extra_delay).radius()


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
    dense: bool = False,
) -> Margins:
    """Stability, gain margins (up and down) and delay margin of the loop.

    Bisection on the stability of the loop: no root of det(zI - M) outside the unit
    circle (:class:`LoopCore`; ``dense=True``: the spectral radius of
    :func:`closed_loop_matrix` below 1, the reference). The two agree on every probe
    unless a probe's loop has a root within ~1e-12 of the unit circle, so the margins
    are the same or, at worst, one bisection step apart (0.06 % in gain, one sample in
    delay); ``spectral_radius`` agrees to ~1e-14 (:func:`loop_radius`).
    """

    def stable(gain: float = 1.0, extra: int = 0) -> bool:
        if dense:
            m = closed_loop_matrix(plant, gains, speed, model, smith, gain, extra)
            return spectral_radius(m) < 1.0
        return not _Roots(plant, gains, speed, model, smith, gain, extra).exceeds(1.0)

    if dense:
        r0 = spectral_radius(closed_loop_matrix(plant, gains, speed, model, smith))
    else:
        r0 = loop_radius(plant, gains, speed, model, smith)
    if r0 >= 1.0:
        return Margins(r0, 1.0, 1.0, 0.0)

    up = _log_bisect(stable, 10.0)
    down = _log_bisect(stable, 0.01)
    extra = 0
    max_extra = int(round(2.0 / plant.dt))
    step = 1
    while extra + step <= max_extra and stable(1.0, extra + step):
        extra += step
        step *= 2
    while step > 1:  # refine the last doubling
        step //= 2
        if extra + step <= max_extra and stable(1.0, extra + step):
            extra += step
    return Margins(r0, up, down, extra * plant.dt)


def _log_bisect(stable: Callable[[float], bool], limit: float) -> float:
    """Gain factor between 1 (stable) and ``limit`` where the loop turns unstable.

    Returns ``limit`` if the loop is still stable there; 12 halvings of the log
    interval give a resolution of 0.06 % on [1, 10].
    """
    if stable(limit):
        return limit
    lo, hi = 1.0, limit
    for _ in range(12):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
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
    dense: bool = False,
) -> tuple[PIDGains, float, float]:
    """Detune ``gains`` for the Smith loop that is most robust to model errors of ``spread``.

    K_P and the integral gain K_P/T_I are scaled together by alpha (T_I, T_D
    kept), alpha = 0.85^k, k = 0, 2, .., 30. For each alpha the loop is evaluated with
    the nominal model and every model of :func:`model_errors`; the alpha whose
    *worst* closed-loop decay rate sigma = -ln(rho) / T_s is largest wins. With
    feedforward of the predicted motion the feedback only mops up residuals, so
    a detuned loop costs little accuracy and buys stability.

    ``dense=True``: every radius by :func:`spectral_radius` of :func:`closed_loop_matrix`
    (the reference); by default by the structured method (:func:`loop_radius`), and per
    alpha only the worst model's radius is computed in full: the models are taken worst
    (at the previous alpha) first, and the others are only asked whether a root lies
    outside the largest radius so far (one count each).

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
    Cost. Dense (``dense=True``): 16 alphas x 7 models = 112 eigenvalue problems of
    size ~2 (m + 1) + 14 (m the dead time in samples; both delay lines are states, and
    the model's differs from the plant's when tau is perturbed): measured (AMD EPYC,
    one BLAS thread, dt = 0.01 s) 0.5 / 2.8 / 12 / 48 / 112 s per call at tau = 0.5 /
    1 / 2 / 3 / 5 s, growth ~ tau^2.3 (issue 11). Structured (default): per alpha one
    radius (~12 counts of ~2 (m + 13) core evaluations each, then Newton) and one count
    per other model, O(m) each: measured on the same 2-core AMD EPYC, 0.15-0.2 / 0.2 /
    0.3 / 0.4 / 0.55 s per call at the same dead times, and
    :func:`heavecomp.control.build.robust_tuning`, which calls this for up to 5 spreads
    once per dead time and caches the result on disk, 0.7-1.1 / 0.6-0.8 / 0.9-1.3 /
    1.1-1.9 / 1.6-2.3 s from a cold cache in displacement mode (two runs on the shared
    machine; 0.1-0.6 s in speed mode, where the first spread usually suffices) (issue
    18; numba's compiled kernels already on disk: a first compile adds ~2-3 s once).

    Agreement with the dense design, checked on tau = 0.1, 0.2, 0.3, 0.5, 0.7, 1, 1.5,
    2, 3 s (and 5 s, displacement mode, spreads 0.1-0.4), both modes, every spread of
    ``robust_tuning``: the same alpha everywhere (so the same gains, bit for bit);
    sigma within 5e-11 relative for spreads > 0 (1 / (1 - rho) times the radii's
    ~1e-14). With spread 0 every model is the perfect one, whose dense radius is
    perturbed by the spurious ring of :class:`LoopCore` (3e-9 at 0.5 s in speed mode,
    6e-5 at 1 s, the ring itself beyond: sigma 9.44 1/s instead of 11.2 at 1.5 s);
    here sigma is the true one, and alpha the same.
    """
    from dataclasses import replace

    models = [plant, *model_errors(plant, spread).values()]
    order = list(range(len(models)))  # worst model first
    best = (-math.inf, 1.0)
    for k in range(0, 31, 2):
        alpha = 0.85**k
        g = replace(gains, kp=gains.kp * alpha)
        if dense:
            rho = max(spectral_radius(closed_loop_matrix(plant, g, speed, m)) for m in models)
        else:
            rho, worst = _worst_radius([_Roots(plant, g, speed, models[i]) for i in order])
            order.insert(0, order.pop(worst))
        sigma = -math.log(rho) / plant.dt if rho > 0 else math.inf
        if sigma > best[0]:
            best = (sigma, alpha)
    sigma, alpha = best  # sigma <= 0: no alpha is stable for every model; the least bad
    return replace(gains, kp=gains.kp * alpha), alpha, sigma


def _worst_radius(loops: Sequence[_Roots]) -> tuple[float, int]:
    """The largest spectral radius of ``loops`` and the index of a loop that has it.

    The first loop's radius in full; each other loop only if a root of it lies
    outside the largest radius so far (then its radius, bracketed from there).
    """
    rho, worst = loops[0].radius(), 0
    for i, lp in enumerate(loops[1:], 1):
        if lp.exceeds(rho):
            rho, worst = lp.radius(lo=rho), i
    return rho, worst
