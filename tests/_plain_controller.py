"""The paper's controller (pid-smith-ar, displacement mode) written plainly from its
equations, in numpy: a test reference sharing no code with :mod:`heavecomp.control` or
:mod:`heavecomp.predict`.

- AR (section 4.4): the MRU samples decimated by block means of ``dec`` samples,
  time-stamped at the block's centre (heavecomp's documented convention); order by
  AIC as printed, eq. (26)-(27), I(p) = ln(S_p / N) + 2 p / N over p = 1..p_max, each
  order on its own N - p equations (eq. 16-18); least squares eq. (23); RLS eq.
  (24)-(25) on every new block mean; the multi-step forecast with earlier forecasts
  substituted (eq. 28 as printed has an off-by-one index and uses unmeasured samples:
  the repository documents this and does the standard recursion, followed here); the
  reference tau ahead interpolated linearly between the AR samples.
- Smith predictor eq. (11)-(14): two copies of the linear drive model (eq. 1-4,
  discretised here by the matrix exponential, zero-order hold), one under the command,
  one under the command delayed by the dead time; their displacement difference is
  added to the measured displacement (eq. 13/14 are printed identically; the code's
  documented standard Smith structure is followed).
- PID eq. (9)-(10): rectangular integral (in command units, preset to the holding
  spool at engagement: bumpless), the derivative of eq. (10) filtered T_D / N
  (backward Euler), the reference faded in over ``ramp`` seconds by
  3 s^2 - 2 s^3 (heavecomp's documented fade-in).

Only where no limit acts (no speed clip, no stroke guard, no fault): the test checks
the engine's flags over the window.
"""

from __future__ import annotations

import math

import _plain_drive as plain
import numpy as np
from scipy.linalg import expm


def block_means(z: np.ndarray, dec: int) -> np.ndarray:
    """Means of consecutive blocks of ``dec`` samples."""
    n = z.shape[0] // dec
    return z[:n * dec].reshape(n, dec).mean(axis=1)


def design(x: np.ndarray, p: int) -> tuple[np.ndarray, np.ndarray]:
    """Phi (eq. 18) and X (eq. 17) of order p."""
    n = x.shape[0]
    phi = np.column_stack([x[p - j:n - j] for j in range(1, p + 1)])
    return phi, x[p:]


def aic_order(x: np.ndarray, p_max: int) -> int:
    """argmin_p of eq. (27) as printed."""
    n = x.shape[0]
    crit = []
    for p in range(1, p_max + 1):
        phi, big_x = design(x, p)
        a = np.linalg.lstsq(phi, big_x, rcond=None)[0]
        s_p = float(np.sum((big_x - phi @ a) ** 2))  # eq. (26)
        crit.append(math.log(s_p / n) + 2.0 * p / n)
    return int(np.argmin(crit)) + 1


class PlainAR:
    """AR(p) by least squares (eq. 23), then RLS (eq. 24-25), forecasts (eq. 28)."""

    def __init__(self, train: np.ndarray, p: int) -> None:
        phi, big_x = design(train, p)
        self.P = np.linalg.inv(phi.T @ phi)  # P_N of eq. (24)
        self.a = self.P @ (phi.T @ big_x)  # eq. (23)
        self.hist = train[::-1][:p].copy()  # x(N), x(N-1), ...

    def update(self, x_new: float) -> None:
        phi = self.hist
        g = self.P @ phi
        denom = 1.0 + phi @ g
        self.a = self.a + g / denom * (x_new - phi @ self.a)  # eq. (25), M = g / denom
        # eq. (24): (I - P phi phi^T / denom) P = P - g g^T / denom (P symmetric), written
        # symmetric so that rounding keeps P symmetric
        self.P = self.P - np.outer(g, g) / denom
        self.hist = np.concatenate([[x_new], self.hist[:-1]])

    def forecasts(self, steps: int) -> np.ndarray:
        """[x(N), x_hat(N+1), ..., x_hat(N+steps)]."""
        seq = list(self.hist[::-1])
        p = self.a.shape[0]
        for _ in range(steps):
            seq.append(float(np.dot(self.a, seq[-1:-p - 1:-1])))
        return np.array([self.hist[0], *seq[len(self.hist):]])


def linear_model(w) -> tuple[np.ndarray, np.ndarray]:
    """A, B of the linear drive (eq. 1-4, deviations about the holding pressure), inputs
    (u, g + a_P), from the plain drive's numbers."""
    d = plain.drive_numbers(w)
    c = d["c4"]
    kce = d["kc"] + d["leak"]
    a = np.array([[-1.0 / d["tv"], 0, 0, 0],
                  [c * d["kq"], -c * kce, 0, -c * d["dm"]],
                  [0, 0, 0, 1.0],
                  [0, d["dm"] / d["inertia"], 0, -d["bm"] / d["inertia"]]])
    b = np.array([[1.0 / d["tv"], 0],
                  [0, c * d["kc"] * d["p_hold"] / plain.GRAVITY],
                  [0, 0],
                  [0, d["load"] / d["inertia"]]])
    return a, b


def zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation."""
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a, b
    e = expm(big * dt)
    return e[:n, :n], e[:n, n:]


def commands(w, gains, z_meas: np.ndarray, y: np.ndarray, k_on: int, k_end: int,
             dt: float, delay: float, p: int, dec: int = 10, ramp: float = 10.0,
             use_ar: bool = True) -> np.ndarray:
    """The commands u[k_on .. k_end] of pid-smith-ar in displacement mode, fed the MRU
    samples ``z_meas`` and the encoder displacements ``y`` (open loop)."""
    d = plain.drive_numbers(w)
    a, b = linear_model(w)
    phi, gam = zoh(a, b, dt)
    m = int(round(delay / dt))
    x_hold = np.array([d["hold_spool"], d["p_hold"], 0.0, 0.0])
    xf, xs = x_hold.copy(), x_hold.copy()
    line = [d["hold_spool"]] * m  # the model's dead time: u[k-m] .. u[k-1]
    ar = PlainAR(block_means(z_meas[:k_on], dec), p)
    n_fc = int(math.ceil(delay / (dt * dec))) + 3
    fc = ar.forecasts(n_fc)
    t_last = (k_on - 1 - 0.5 * (dec - 1)) * dt
    integral, deriv, e_prev, have_prev = d["hold_spool"], 0.0, 0.0, False
    out = np.empty(k_end - k_on + 1)
    for k in range(k_on, k_end + 1):
        t = k * dt
        if k % dec == dec - 1:  # a block completes: RLS, new forecasts
            ar.update(float(np.mean(z_meas[k - dec + 1:k + 1])))
            fc = ar.forecasts(n_fc)
            t_last = (k - 0.5 * (dec - 1)) * dt
        h = (t + delay - t_last) / (dt * dec)
        j = int(h)
        r_pos = (1.0 - (h - j)) * fc[j] + (h - j) * fc[j + 1] if use_ar else z_meas[k]
        s = min(max((t - k_on * dt) / ramp, 0.0), 1.0)
        r = s * s * (3.0 - 2.0 * s) * r_pos
        f = y[k] + d["r_eff"] * (xf[2] - xs[2])  # Smith, eq. (11)-(14)
        e = r - f
        if gains.td > 0.0 and have_prev:
            tf = gains.td / gains.n_filter
            deriv = (tf * deriv + gains.td * (e - e_prev)) / (tf + dt)
        if math.isfinite(gains.ti):
            integral += gains.kp * dt / gains.ti * e
        u = gains.kp * (e + deriv) + integral  # eq. (9)-(10)
        e_prev, have_prev = e, True
        out[k - k_on] = u
        xf = phi @ xf + gam @ np.array([u, plain.GRAVITY])
        xs = phi @ xs + gam @ np.array([line.pop(0), plain.GRAVITY])
        line.append(u)
    return out
