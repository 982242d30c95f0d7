"""The system: one noun for the compensated crane that every layer takes.

A :class:`System` is everything that stays the same from one run to the next: the
winch and its hydraulic drive, the crane vessel and its tip, the motion reference unit
(MRU), the rope between hook and load, the hydraulic supply, the loop's dead time and
period, and the model of the true drive. What varies per run (the sea or a measured
motion, the mode, the seed, the timeline, a fault, the operator) is the
:class:`heavecomp.scenarios.Scenario`, which holds a system. The controllers are built
from a system (:func:`heavecomp.control.build.build_controller`), the live loop and
the operability studies take one, and a rig file describes one
(:meth:`heavecomp.rig.Rig.system`).

All values are SI units. The defaults are AHC-Bench v2's system
(``shared/benchmark/AHC-BENCH.md``): the paper's 200 t drive, the default crane barge,
an MRU with 0.02 m white noise and no lag, a rigid rope, an ideal supply, 0.5 s of
dead time at 100 Hz, the orifice drive resolved at 1 ms with its end stop.

The rope and the supply are placeholders that say what today's model assumes (a rigid
rope, a supply at constant pressure); the sea-realistic rig of AHC-Bench v3 fills them
in.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import TYPE_CHECKING

from heavecomp._validation import (
    HeavecompInputError,
    require_choice,
    require_nonnegative,
    require_range,
)
from heavecomp.hydraulics import HydraulicWinch
from heavecomp.vessel import CraneVessel

if TYPE_CHECKING:
    from heavecomp.plant import DiscreteDrive, Plant

__all__ = ["MRU", "Rope", "Supply", "System", "SYSTEM_FIELDS"]


@dataclass(frozen=True)
class MRU:
    """The motion reference unit on the crane tip.

    Attributes
    ----------
    noise_std : float
        Standard deviation of its white measurement noise on each sample [m].
    latency : float
        Its output lags the motion by this much [s] (its filters and its link, before
        the loop's dead time): a sample at t_k measures z(t_k - latency); the
        predictors forecast the dead time plus this ahead.
    """

    noise_std: float = 0.02
    latency: float = 0.0

    def __post_init__(self) -> None:
        require_nonnegative("noise_std [m]", self.noise_std)
        require_range("mru_latency [s]", self.latency, 0.0, 2.0)


@dataclass(frozen=True)
class Rope:
    """The rope between hook and load. ``kind`` "rigid": the load moves with the hook."""

    kind: str = "rigid"

    def __post_init__(self) -> None:
        require_choice("rope kind", self.kind, ("rigid",))


@dataclass(frozen=True)
class Supply:
    """The hydraulic supply. ``kind`` "ideal": the winch's supply pressure at any flow."""

    kind: str = "ideal"

    def __post_init__(self) -> None:
        require_choice("supply kind", self.kind, ("ideal",))


@dataclass(frozen=True)
class System:
    """The compensated crane (SI units; see the module docstring).

    Attributes
    ----------
    winch : HydraulicWinch
        The winch and its valve-controlled hydraulic drive.
    vessel : CraneVessel or None
        Crane vessel and tip P; None is the default crane barge
        (:meth:`heavecomp.vessel.CraneVessel.default`).
    mru : MRU
        The motion reference unit.
    rope : Rope
        The rope between hook and load.
    supply : Supply
        The hydraulic supply.
    delay : float
        Loop dead time tau [s] (sensor, network, valve electronics).
    dt : float
        Controller period [s].
    plant_kind : str
        The true drive's valve model: "orifice" (AHC-Bench v2) or "linear" (the
        paper's eq. (1)-(4), as the controllers' model; :class:`heavecomp.plant.Plant`).
    plant_step : float
        Longest integration step of the plant [s] (AHC-Bench: <= 1 ms); relief valves,
        end stop, spool saturation and the orifice are resolved at it.
    end_stop : bool
        Whether the hard end stop at +-stroke acts (False: only the controllers' stroke
        guard keeps the hook within the stroke).
    """

    winch: HydraulicWinch = field(default_factory=HydraulicWinch)
    vessel: CraneVessel | None = None
    mru: MRU = field(default_factory=MRU)
    rope: Rope = field(default_factory=Rope)
    supply: Supply = field(default_factory=Supply)
    delay: float = 0.5
    dt: float = 0.01
    plant_kind: str = "orifice"
    plant_step: float = 1.0e-3
    end_stop: bool = True

    def __post_init__(self) -> None:
        from heavecomp.plant import PLANTS

        for name, kind in (("winch", HydraulicWinch), ("mru", MRU), ("rope", Rope),
                           ("supply", Supply)):
            if not isinstance(getattr(self, name), kind):
                raise HeavecompInputError(f"{name} must be a {kind.__module__}.{kind.__name__}")
        if self.vessel is not None and not isinstance(self.vessel, CraneVessel):
            raise HeavecompInputError("vessel must be a heavecomp.vessel.CraneVessel or None")
        require_range("delay [s]", self.delay, 0.0, 5.0)
        require_range("dt [s]", self.dt, 1e-4, 0.1)
        require_choice("plant", self.plant_kind, PLANTS)
        require_range("plant_step [s]", self.plant_step, 1e-6, 0.1)

    def with_(self, **changes: object) -> System:
        """A copy with some fields changed (validated again); ``noise_std`` and
        ``mru_latency`` change the MRU's."""
        mru = {k: changes.pop(key) for key, k in (("noise_std", "noise_std"),
                                                   ("mru_latency", "latency"))
               if key in changes}
        if mru:
            changes["mru"] = replace(changes.get("mru", self.mru), **mru)
        return replace(self, **changes)

    def drive(self) -> DiscreteDrive:
        """The drive's linear model with the loop's dead time, sampled at ``dt``: the
        controllers' internal model (cached per winch, dead time and period)."""
        from heavecomp.plant import drive_of

        return drive_of(self.winch, self.delay, self.dt)

    def plant(self) -> Plant:
        """The true drive (:class:`heavecomp.plant.Plant`; cached per drive)."""
        from heavecomp.plant import plant_of

        return plant_of(self.winch, self.delay, self.dt, self.plant_kind, self.plant_step,
                        self.end_stop)

    def crane_vessel(self) -> CraneVessel:
        """The crane vessel (the default crane barge if :attr:`vessel` is None)."""
        return CraneVessel.default() if self.vessel is None else self.vessel


#: the keyword names a :class:`System` takes through :meth:`System.with_` (and that
#: :meth:`heavecomp.scenarios.Scenario.with_` and ``bench_scenario`` route to it)
SYSTEM_FIELDS = frozenset({f.name for f in fields(System)} | {"noise_std", "mru_latency"})
