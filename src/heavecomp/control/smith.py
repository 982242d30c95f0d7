"""Smith predictor (paper section 4.3, eq. (11)-(14)).

The controller G_c(s) sees the feedback ``y + G(s) u - G(s) e^{-tau s} u``:
the plant output plus the parallel compensator ``G_k(s) = G(s)(1 - e^{-tau s})``
of Fig. 3, run on an internal model. With a perfect model the delayed terms
cancel and the loop is closed around the delay-free model G(s), so that

    Y/R = G_c G e^{-tau s} / (1 + G_c G)

the closed-loop response of the delay-free loop, delayed by tau.

Note on the paper: eq. (13) and (14) are printed identically and eq. (12)'s
denominator is written as ``1 + G_c G e^{-tau s} + G_c G_k``; with
``G_k = G (1 - e^{-tau s})`` this *is* ``1 + G_c G`` (eq. 13). What the code does
is the standard Smith structure above: two copies of the internal model, one
driven by the command as sent and one by the command delayed by the model's
dead time, their output difference added to the measured output.
"""

from __future__ import annotations

import numpy as np

from heavecomp.delay import DelayLine
from heavecomp.hydraulics import GRAVITY
from heavecomp.plant import DiscreteDrive

__all__ = ["SmithPredictor"]


class SmithPredictor:
    """Internal model G(s) and G(s) e^{-tau s} of the drive.

    Parameters
    ----------
    model : DiscreteDrive
        Internal model (may differ from the true plant: wrong tau, gain, omega_h).
    speed : bool
        True if the controlled variable is the hook speed (speed compensation,
        section 5.1), False for the displacement (section 5.2).
    """

    def __init__(self, model: DiscreteDrive, speed: bool) -> None:
        self.model = model
        self.speed = speed
        self._undelayed = DiscreteDrive(
            winch=model.winch,
            dead_time=type(model.dead_time)(0.0, model.dt),
            phi_a=np.eye(4),
            gam_a=np.zeros((4, 2)),
            phi_b=model.phi_a @ model.phi_b,
            gam_b=model.phi_b @ model.gam_a + model.gam_b,
            c_pos=model.c_pos,
            c_vel=model.c_vel,
            x_hold=model.x_hold,
        )
        self.reset()

    def reset(self, u0: float | None = None) -> None:
        """Start both model copies at the holding equilibrium with command ``u0``."""
        u0 = self.model.winch.hold_spool if u0 is None else u0
        self.x_fast = self.model.x_hold.copy()
        self.x_slow = self.model.x_hold.copy()
        self.line = DelayLine(self.model.dead_time, initial=u0)

    @property
    def correction(self) -> float:
        """G u - G e^{-tau s} u at the current sample [m or m/s]: add it to the feedback."""
        return self.model.output(self.x_fast, self.speed) - self.model.output(
            self.x_slow, self.speed
        )

    @property
    def predicted_output(self) -> float:
        """Output of the delay-free model G u [m or m/s]."""
        return self.model.output(self.x_fast, self.speed)

    def update(self, u: float) -> None:
        """Advance both model copies by one period under command ``u``."""
        self.x_fast = self._undelayed.step(self.x_fast, u, u, GRAVITY)
        first, second = self.line.push(u)
        self.x_slow = self.model.step(self.x_slow, first, second, GRAVITY)
