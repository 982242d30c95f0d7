"""The winch drive discretised exactly for a digital loop with a dead time.

:class:`DiscreteDrive` holds the zero-order-hold matrices of
:func:`heavecomp.hydraulics.state_space` for one controller period, split at
the fractional part of the dead time (see :mod:`heavecomp.delay`), so that the
same object steps the plant in the simulation engine and the internal model of
the Smith predictor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heavecomp.delay import DeadTime
from heavecomp.hydraulics import HydraulicWinch, discretize, state_space

__all__ = ["DiscreteDrive"]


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


