"""AHC-Bench v2, the standard scenario set (``shared/benchmark/AHC-BENCH.md``), as data.

One definition, used by ``reproduce``, ``simulate``, the tests and sweeps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from heavecomp._validation import (
    HeavecompInputError,
    require_choice,
    require_finite,
    require_positive,
    require_range,
)
from heavecomp.controllers import names as controller_names
from heavecomp.sea import SeaState
from heavecomp.system import SYSTEM_FIELDS, System

__all__ = [
    "BenchCase",
    "AHC_BENCH",
    "FAULT_KINDS",
    "SensorFault",
    "Scenario",
    "MODES",
    "CONTROLLER_NAMES",
    "bench_tp",
    "bench_scenario",
]

MODES = ("speed", "displacement")
#: AHC-Bench's controllers, the paper's four (the registry's "paper" tag)
CONTROLLER_NAMES = controller_names("paper")


@dataclass(frozen=True)
class BenchCase:
    """One AHC-Bench sea state with the paper's results for it.

    Attributes
    ----------
    case : str
        Case label (S1..S6).
    hs : float
        Significant wave height h_1/3 [m].
    tp : float
        Peak period [s] (our definition; the paper gives only Hs).
    paper_hc : float
        Table 1, speed compensation accuracy Hc, a fraction.
    paper_pc : float
        Table 2, displacement compensation accuracy Pc, a fraction.
    """

    case: str
    hs: float
    tp: float
    paper_hc: float
    paper_pc: float


@dataclass(frozen=True)
class _Bench:
    cases: tuple[BenchCase, ...]
    gamma: float = 3.3
    sigma_a: float = 0.07
    sigma_b: float = 0.09
    heading: float = math.radians(150.0)
    system: System = field(default_factory=System)
    t_on: float = 100.0
    t_end: float = 700.0
    t_metric: float = 120.0
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    controllers: tuple[str, ...] = CONTROLLER_NAMES
    version: str = "AHC-Bench v2"


AHC_BENCH = _Bench(
    cases=(
        BenchCase("S1", 0.5, 5.5, 0.9161, 0.9087),
        BenchCase("S2", 1.0, 6.5, 0.9327, 0.9351),
        BenchCase("S3", 1.25, 7.0, 0.9355, 0.9446),
        BenchCase("S4", 2.0, 8.0, 0.9241, 0.9488),
        BenchCase("S5", 2.5, 8.5, 0.9198, 0.9372),
        BenchCase("S6", 3.0, 9.0, 0.8972, 0.9388),
    )
)
"""AHC-Bench v2: six JONSWAP sea states, the loop, timeline, noise and seeds.

v2 keeps v1's sea states, MRU, timeline and seeds; its plant is the orifice drive
resolved at 1 ms, and every limit is counted (``shared/benchmark/AHC-BENCH.md``). Its
system (drive, vessel, MRU with 0.02 m white noise, 0.5 s dead time at 100 Hz, the
orifice plant at 1 ms) is :class:`heavecomp.system.System`'s default.
"""


FAULT_KINDS = ("dropout", "spike", "frozen", "bias")


@dataclass(frozen=True)
class SensorFault:
    """A fault of the MRU's output from ``start`` for ``duration`` (SI units).

    Attributes
    ----------
    kind : str
        One of :data:`FAULT_KINDS`.
    start : float
        When it begins [s] (simulation time).
    duration : float
        How long it lasts [s].
    size : float
        Outlier size of a ``spike``, offset of a ``bias`` [m] (unused otherwise).
    """

    kind: str
    start: float
    duration: float
    size: float = 5.0

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise HeavecompInputError(
                f"--fault: must be one of {', '.join(FAULT_KINDS)}, got {self.kind!r}")
        require_positive("--fault-at [s]", self.start)
        require_positive("--fault-for [s]", self.duration)
        require_finite("--fault-size [m]", self.size)
        if abs(self.size) > 1e3:
            raise HeavecompInputError(
                f"--fault-size: must be within +-1000 m, got {self.size:g} m")

    @property
    def end(self) -> float:
        """When it ends [s]."""
        return self.start + self.duration


def bench_tp(hs: float) -> float:
    """AHC-Bench peak period for ``hs`` [m], linearly interpolated (clamped at the ends) [s]."""
    require_positive("hs [m]", hs)
    xs = [c.hs for c in AHC_BENCH.cases]
    ys = [c.tp for c in AHC_BENCH.cases]
    return float(np.interp(hs, xs, ys))


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run of a system, except the controller: what varies per run.

    Parameters
    ----------
    sea : SeaState
        Sea state (long-crested).
    mode : str
        "speed" (section 5.1, eq. 29) or "displacement" (section 5.2, eq. 30).
    seed : int
        Seed of the sea and of the MRU noise.
    system : System
        The compensated crane: drive, vessel, MRU, rope, supply, dead time, period,
        plant (:class:`heavecomp.system.System`; default: AHC-Bench v2's).
    t_on : float
        Compensation switched on [s] (MRU data is collected before).
    t_end : float
        End of the run [s].
    t_metric : float
        Start of the metric window [s].
    operator_speed : float
        Operator's lowering (+) / lifting (-) hook speed superimposed from t_on [m/s].
    t_off : float or None
        Compensation switched off (faded out) at this time [s]; None: stays on.
        The metric window then ends at ``t_off``.
    fault : SensorFault or None
        A fault of the MRU's output injected into the run; None: a healthy MRU.

    :meth:`with_` and :func:`bench_scenario` also take the system's fields
    (``delay=0.7``, ``winch=...``, ``noise_std=...``) and change the system.
    """

    sea: SeaState
    mode: str = "displacement"
    seed: int = 0
    system: System = field(default_factory=System)
    t_on: float = AHC_BENCH.t_on
    t_end: float = AHC_BENCH.t_end
    t_metric: float = AHC_BENCH.t_metric
    operator_speed: float = 0.0
    t_off: float | None = None
    fault: SensorFault | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.system, System):
            raise HeavecompInputError("system must be a heavecomp.system.System")
        if self.fault is not None:
            if not isinstance(self.fault, SensorFault):
                raise HeavecompInputError("fault must be a heavecomp.scenarios.SensorFault"
                                          " or None")
            if self.fault.start <= self.t_on or self.fault.end >= self.t_end:
                raise HeavecompInputError(
                    f"--fault-at/--fault-for: the fault ({self.fault.start:g} to"
                    f" {self.fault.end:g} s) must lie within the compensated run"
                    f" ({self.t_on:g} to {self.t_end:g} s)")
        require_choice("mode", self.mode, MODES)
        if not isinstance(self.seed, int | np.integer) or self.seed < 0:
            raise HeavecompInputError(f"seed must be a whole number >= 0, got {self.seed!r}")
        require_positive("t_on [s]", self.t_on)
        require_range("t_end [s]", self.t_end, self.t_on, 1e7, lo_open=True)
        require_range("t_metric [s]", self.t_metric, self.t_on, self.t_end, hi_open=True)
        if self.t_off is not None:
            require_range("t_off [s]", self.t_off, self.t_metric, self.t_end, lo_open=True)
        v_max = self.system.winch.spec.max_speed
        require_range("operator_speed [m/s]", self.operator_speed, -v_max, v_max)

    @property
    def speed_mode(self) -> bool:
        """True for the speed compensation system."""
        return self.mode == "speed"

    @property
    def t_metric_end(self) -> float:
        """End of the metric window [s]: t_off if compensation is switched off, else t_end."""
        return self.t_end if self.t_off is None else self.t_off

    def with_(self, **changes: object) -> Scenario:
        """A copy with some fields changed (validated again); the system's fields
        (:data:`heavecomp.system.SYSTEM_FIELDS`) change its system."""
        return replace(self, **_route(self.system, changes))


def _route(system: System, changes: dict) -> dict:
    """``changes`` with the system's fields applied to ``system`` (as ``system=``)."""
    own = {k: changes.pop(k) for k in list(changes) if k in SYSTEM_FIELDS}
    if own:
        changes["system"] = changes.get("system", system).with_(**own)
    return changes


def bench_scenario(case: BenchCase, mode: str, seed: int, **changes: object) -> Scenario:
    """The AHC-Bench scenario for ``case`` in ``mode`` with ``seed`` (``changes``: fields
    of the scenario or of its system, as :meth:`Scenario.with_`)."""
    b = AHC_BENCH
    sea = SeaState(
        hs=case.hs, tp=case.tp, gamma=b.gamma, sigma_a=b.sigma_a, sigma_b=b.sigma_b,
        heading=b.heading,
    )
    return Scenario(sea=sea, mode=mode, seed=seed, **_route(b.system, dict(changes)))
