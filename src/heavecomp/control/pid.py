"""Digital PID controller of eq. (9)-(10), with anti-windup and a filtered derivative.

eq. (9):  u(t) = K_P [e(t) + 1/T_I int_0^t e dt + T_D de/dt]
eq. (10): int_0^t e dt ~ T_s sum_{i<=k} e(i),   de/dt ~ (e(k) - e(k-1)) / T_s

The derivative is filtered, D(s) = T_D s / (1 + T_D s / N), discretised by
backward Euler; with N -> inf it is exactly eq. (10)'s difference. Integration
is conditional (clamping anti-windup): the integral does not grow while the
output is saturated in the direction the error pushes it. The integral is
stored in command units, so that :meth:`PID.reset` can preset it for a bumpless
transfer (the first output equals the command already applied).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from heavecomp._validation import HeavecompInputError, require_nonnegative, require_positive

__all__ = ["PIDGains", "PID"]


@dataclass(frozen=True)
class PIDGains:
    """Gains of eq. (9).

    Parameters
    ----------
    kp : float
        Proportional gain K_P [command units per error unit].
    ti : float
        Integral time T_I [s]; ``math.inf`` switches the integral off.
    td : float
        Derivative time T_D [s]; 0 switches the derivative off.
    n_filter : float
        Derivative filter ratio N [-]: the filter time constant is T_D / N.
    """

    kp: float
    ti: float = math.inf
    td: float = 0.0
    n_filter: float = 10.0

    def __post_init__(self) -> None:
        require_nonnegative("kp", self.kp)
        if not (self.ti > 0.0):
            raise HeavecompInputError(f"ti [s] must be > 0 (inf for no integral), got {self.ti!r}")
        require_nonnegative("td [s]", self.td)
        require_positive("n_filter", self.n_filter)


class PID:
    """Positional digital PID, eq. (9)-(10).

    Parameters
    ----------
    gains : PIDGains
        K_P, T_I, T_D, N.
    dt : float
        Sampling period T_s [s].
    u_min, u_max : float
        Output limits [command units].
    """

    def __init__(self, gains: PIDGains, dt: float, u_min: float, u_max: float) -> None:
        require_positive("dt [s]", dt)
        if not u_min < u_max:
            raise HeavecompInputError(f"u_min must be < u_max, got {u_min!r} >= {u_max!r}")
        self.gains = gains
        self.dt = float(dt)
        self.u_min = float(u_min)
        self.u_max = float(u_max)
        self.reset()

    def reset(self, u0: float = 0.0) -> None:
        """Clear the state; preset the integral so that zero error gives output ``u0``."""
        self.integral = float(u0)  # [command units]
        self.derivative = 0.0  # filtered T_D de/dt [error units]
        self.e_prev = math.nan  # no previous error yet: first derivative is 0

    def step(self, e: float, u_ff: float = 0.0) -> float:
        """One controller period: error ``e`` (+ feedforward ``u_ff``) in, saturated command out."""
        g = self.gains
        # eq. (10), derivative difference (0 on the first sample), with filter T_D/N
        if g.td > 0.0 and not math.isnan(self.e_prev):
            tf = g.td / g.n_filter
            self.derivative = (tf * self.derivative + g.td * (e - self.e_prev)) / (tf + self.dt)
        self.e_prev = e
        # eq. (10), rectangular integral T_s sum e(i), kept in command units
        integral = self.integral
        if math.isfinite(g.ti):
            integral += g.kp * self.dt / g.ti * e
        u = g.kp * (e + self.derivative) + integral + u_ff
        # clamping anti-windup: freeze the integral while it pushes further into a limit
        if (u > self.u_max and e > 0.0) or (u < self.u_min and e < 0.0):
            u = g.kp * (e + self.derivative) + self.integral + u_ff
        else:
            self.integral = integral
        return min(max(u, self.u_min), self.u_max)
