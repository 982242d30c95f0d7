"""The full-rate traces of a run and the bits of their limit flags."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Traces", "SPEED_LIMIT", "STROKE_GUARD", "FAULT", "OPERATOR_LIMITED", "LIMIT_BITS"]


#: bits of :attr:`Traces.flags` set by the controller (the plant's are
#: :data:`heavecomp.plant.RELIEF`, ``END_STOP``, ``SPOOL_SATURATION``: 1, 2, 4)
SPEED_LIMIT, STROKE_GUARD = 8, 16
#: the bit of a period the controller spent in its fail-safe after a fault
#: (:mod:`heavecomp.control.health`), and of one the operator's speed was limited
FAULT, OPERATOR_LIMITED = 32, 64
LIMIT_BITS = 1 | 2 | 4 | SPEED_LIMIT | STROKE_GUARD  # the physical and controller limits


@dataclass
class Traces:
    """Full-rate traces of one run (SI units), sampled at the controller period.

    Attributes
    ----------
    dt : float
        Sample period [s].
    y, v : np.ndarray
        Winch compensation displacement [m] and speed [m/s].
    u : np.ndarray
        Spool command [-].
    p : np.ndarray
        Load pressure [Pa].
    flags : np.ndarray
        Limits that acted from each sample to the next (uint8 bits): relief valve 1,
        end stop 2, spool saturation 4 (the plant, at its sub-steps), speed limit 8,
        stroke guard 16 (the controller clipped its command), fault 32 (the
        controller's fail-safe after a fault) and operator limited 64.
    p_peak, v_peak : np.ndarray
        Largest |load pressure| [Pa] and |hook compensation speed| [m/s] over the
        plant's sub-steps from each sample to the next.
    ar_order : int
        AR order chosen by AIC (0 if no AR).
    operator_speed : float
        The operator's hoisting speed as delivered, after the operator-priority
        limit (:mod:`heavecomp.control.operator`) [m/s].
    """

    dt: float
    y: np.ndarray
    v: np.ndarray
    u: np.ndarray
    p: np.ndarray
    flags: np.ndarray
    p_peak: np.ndarray
    v_peak: np.ndarray
    ar_order: int = 0
    operator_speed: float = 0.0

    @classmethod
    def empty(cls, n: int, dt: float) -> Traces:
        """Zeroed traces for ``n`` samples."""
        z = np.zeros
        return cls(dt, z(n), z(n), z(n), z(n), np.zeros(n, dtype=np.uint8), z(n), z(n))

    @property
    def limited(self) -> np.ndarray:
        """True where any limit acted (:attr:`flags`' limit bits 1-16 not 0)."""
        return (self.flags & LIMIT_BITS) != 0

    @property
    def t(self) -> np.ndarray:
        """Sample times [s]."""
        return np.arange(len(self.y)) * self.dt
