"""AHC-Bench v2, the standard scenario set (``shared/benchmark/AHC-BENCH.md``), as data.

One definition, used by ``reproduce``, ``simulate``, the tests and sweeps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from heavecomp._validation import (
    HeavecompInputError,
    require_choice,
    require_nonnegative,
    require_positive,
    require_range,
)
from heavecomp.controllers import names as controller_names
from heavecomp.hydraulics import HydraulicWinch
from heavecomp.sea import SeaState
from heavecomp.vessel import CraneVessel

if TYPE_CHECKING:
    from heavecomp.simulation.faults import SensorFault

__all__ = [
    "BenchCase",
    "AHC_BENCH",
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
    noise_std: float = 0.02
    dt: float = 0.01
    delay: float = 0.5
    t_on: float = 100.0
    t_end: float = 700.0
    t_metric: float = 120.0
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    controllers: tuple[str, ...] = CONTROLLER_NAMES
    plant_step: float = 1.0e-3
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
resolved at 1 ms, and every limit is counted (``shared/benchmark/AHC-BENCH.md``).
"""


def bench_tp(hs: float) -> float:
    """AHC-Bench peak period for ``hs`` [m], linearly interpolated (clamped at the ends) [s]."""
    require_positive("hs [m]", hs)
    xs = [c.hs for c in AHC_BENCH.cases]
    ys = [c.tp for c in AHC_BENCH.cases]
    return float(np.interp(hs, xs, ys))


@dataclass(frozen=True)
class Scenario:
    """Everything one closed-loop run needs, except the controller.

    Parameters
    ----------
    sea : SeaState
        Sea state (long-crested).
    mode : str
        "speed" (section 5.1, eq. 29) or "displacement" (section 5.2, eq. 30).
    seed : int
        Seed of the sea and of the MRU noise.
    winch : HydraulicWinch
        The drive.
    delay : float
        Loop dead time tau [s].
    dt : float
        Controller period [s].
    noise_std : float
        MRU noise standard deviation on each sample [m].
    mru_latency : float
        The MRU's output lags the motion by this much [s] (its filters and its link,
        before the loop's dead time): a sample at t_k measures z(t_k - latency). The
        predictors then forecast tau + latency ahead.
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
    vessel : CraneVessel or None
        Crane vessel and tip P; None is the default crane barge
        (:meth:`heavecomp.vessel.CraneVessel.default`).
    plant : str
        The true drive's valve model: "orifice" (AHC-Bench v2, default) or "linear"
        (the paper's eq. (1)-(4), as the controllers' model; :class:`heavecomp.plant.Plant`).
    plant_step : float
        Longest integration step of the plant [s] (AHC-Bench: <= 1 ms); relief
        valves, end stop, spool saturation and the orifice are resolved at it.
    end_stop : bool
        Whether the hard end stop at +-stroke acts (False: only the controllers'
        stroke guard keeps the hook within the stroke).
    fault : SensorFault or None
        A fault of the MRU's output injected into the run
        (:class:`heavecomp.simulation.faults.SensorFault`); None: a healthy MRU.
    """

    sea: SeaState
    mode: str = "displacement"
    seed: int = 0
    winch: HydraulicWinch = field(default_factory=HydraulicWinch)
    delay: float = AHC_BENCH.delay
    dt: float = AHC_BENCH.dt
    noise_std: float = AHC_BENCH.noise_std
    mru_latency: float = 0.0
    t_on: float = AHC_BENCH.t_on
    t_end: float = AHC_BENCH.t_end
    t_metric: float = AHC_BENCH.t_metric
    operator_speed: float = 0.0
    t_off: float | None = None
    vessel: CraneVessel | None = None
    plant: str = "orifice"
    plant_step: float = AHC_BENCH.plant_step
    end_stop: bool = True
    fault: SensorFault | None = None

    def __post_init__(self) -> None:
        from heavecomp.plant import PLANTS
        from heavecomp.simulation.faults import SensorFault

        if self.fault is not None:
            if not isinstance(self.fault, SensorFault):
                raise HeavecompInputError("fault must be a heavecomp.simulation.faults."
                                          "SensorFault or None")
            if self.fault.start <= self.t_on or self.fault.end >= self.t_end:
                raise HeavecompInputError(
                    f"--fault-at/--fault-for: the fault ({self.fault.start:g} to"
                    f" {self.fault.end:g} s) must lie within the compensated run"
                    f" ({self.t_on:g} to {self.t_end:g} s)")

        require_choice("mode", self.mode, MODES)
        require_choice("plant", self.plant, PLANTS)
        require_range("plant_step [s]", self.plant_step, 1e-6, 0.1)
        if not isinstance(self.seed, int | np.integer) or self.seed < 0:
            raise HeavecompInputError(f"seed must be a whole number >= 0, got {self.seed!r}")
        require_range("delay [s]", self.delay, 0.0, 5.0)
        require_range("dt [s]", self.dt, 1e-4, 0.1)
        require_nonnegative("noise_std [m]", self.noise_std)
        require_range("mru_latency [s]", self.mru_latency, 0.0, 2.0)
        require_positive("t_on [s]", self.t_on)
        require_range("t_end [s]", self.t_end, self.t_on, 1e7, lo_open=True)
        require_range("t_metric [s]", self.t_metric, self.t_on, self.t_end, hi_open=True)
        if self.vessel is not None and not isinstance(self.vessel, CraneVessel):
            raise HeavecompInputError("vessel must be a heavecomp.vessel.CraneVessel or None")
        if self.t_off is not None:
            require_range("t_off [s]", self.t_off, self.t_metric, self.t_end, lo_open=True)
        require_range(
            "operator_speed [m/s]",
            self.operator_speed,
            -self.winch.spec.max_speed,
            self.winch.spec.max_speed,
        )

    @property
    def speed_mode(self) -> bool:
        """True for the speed compensation system."""
        return self.mode == "speed"

    @property
    def t_metric_end(self) -> float:
        """End of the metric window [s]: t_off if compensation is switched off, else t_end."""
        return self.t_end if self.t_off is None else self.t_off

    def with_(self, **changes: object) -> Scenario:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)


def bench_scenario(case: BenchCase, mode: str, seed: int, **changes: object) -> Scenario:
    """The AHC-Bench scenario for ``case`` in ``mode`` with ``seed``."""
    b = AHC_BENCH
    sea = SeaState(
        hs=case.hs, tp=case.tp, gamma=b.gamma, sigma_a=b.sigma_a, sigma_b=b.sigma_b,
        heading=b.heading,
    )
    return Scenario(sea=sea, mode=mode, seed=seed, **changes)
