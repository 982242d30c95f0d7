"""Loop dead time: a pure transport delay between a command and its effect.

The total loop dead time tau (MRU latency, computation, bus and valve pilot
stage lumped together) is modelled as ``u_act(t) = u(t - tau)`` on a
zero-order-held command. With the controller period ``dt`` and
``tau = (m + f) dt`` (m whole samples, 0 <= f < 1), the delayed command seen by
the actuator during the interval [t_k, t_k + dt) is ``u[k-m-1]`` for the first
``f dt`` and ``u[k-m]`` for the rest. Splitting the plant step at ``f dt``
keeps the zero-order-hold discretisation exact for any tau, not only for whole
multiples of ``dt``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from heavecomp._validation import require_positive, require_range

__all__ = ["DeadTime", "DelayLine"]


@dataclass(frozen=True)
class DeadTime:
    """A transport delay on a signal sampled every ``dt``.

    Parameters
    ----------
    delay : float
        tau [s], 0 <= tau <= 60 s.
    dt : float
        Sample period of the delayed (zero-order-held) signal [s].
    """

    delay: float
    dt: float

    def __post_init__(self) -> None:
        require_range("delay [s]", self.delay, 0.0, 60.0)
        require_positive("dt [s]", self.dt)

    @property
    def whole(self) -> int:
        """m, the whole number of samples in tau [-]."""
        return int(math.floor(self.delay / self.dt + 1e-9))

    @property
    def fraction(self) -> float:
        """f, the fraction of a sample left over, 0 <= f < 1 [-]."""
        f = self.delay / self.dt - self.whole
        return 0.0 if f < 1e-9 else f


class DelayLine:
    """Stateful delay line for a zero-order-held command (see :class:`DeadTime`).

    Parameters
    ----------
    dead_time : DeadTime
        The delay.
    initial : float
        Value the line is filled with (the command before t = 0).
    """

    def __init__(self, dead_time: DeadTime, initial: float = 0.0) -> None:
        self.dead_time = dead_time
        self.reset(initial)

    def reset(self, initial: float = 0.0) -> None:
        """Fill the line with ``initial``."""
        self._buf: deque[float] = deque([initial] * (self.dead_time.whole + 1))

    def push(self, u: float) -> tuple[float, float]:
        """Enter command ``u[k]``; return (u[k-m-1], u[k-m]) for the interval [t_k, t_k+dt).

        The actuator sees the first value during the first ``fraction * dt`` of the
        interval and the second for the rest.
        """
        self._buf.append(float(u))
        first = self._buf.popleft()
        return first, self._buf[0]
