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

__all__ = ["MRU", "MRU_MODELS", "MRU_ACCURACIES", "Rope", "Supply", "System", "SYSTEM_FIELDS"]


#: the MRU models: "white" (AHC-Bench v2: i.i.d. noise of ``noise_std`` on each sample),
#: "inertial" (:class:`heavecomp.mru.InertialMRU` of class ``accuracy``), "ideal" (no error)
MRU_MODELS = ("white", "inertial", "ideal")
#: the inertial MRU's accuracy classes (:data:`heavecomp.mru.MRU_CLASSES`)
MRU_ACCURACIES = ("5cm-5pct", "2cm-2pct")


@dataclass(frozen=True)
class MRU:
    """The motion reference unit on the crane tip.

    Attributes
    ----------
    noise_std : float
        Standard deviation of its white measurement noise on each sample [m]; used by
        the "white" model only (the controllers' noise figure in every model).
    latency : float
        Its output lags the motion by this much [s] (its filters and its link, before
        the loop's dead time): a sample at t_k measures z(t_k - latency); the
        predictors forecast the dead time plus this ahead. With the "inertial" model
        it adds to the class's own output latency.
    model : str
        "white" (AHC-Bench v2, the default), "inertial" (an MRU built like the
        instrument, :mod:`heavecomp.mru`) or "ideal" (the true motion, no error).
    accuracy : str
        The inertial MRU's class: "5cm-5pct" (real-time heave, 5 cm or 5 %, the
        default) or "2cm-2pct"; ignored by the other models.
    """

    noise_std: float = 0.02
    latency: float = 0.0
    model: str = "white"
    accuracy: str = "5cm-5pct"

    def __post_init__(self) -> None:
        require_nonnegative("noise_std [m]", self.noise_std)
        require_range("mru_latency [s]", self.latency, 0.0, 2.0)
        require_choice("MRU model", self.model, MRU_MODELS)
        require_choice("MRU accuracy", self.accuracy, MRU_ACCURACIES)

    @property
    def white_noise(self) -> float:
        """The white noise added to each sample [m]: ``noise_std`` for "white", else 0."""
        return self.noise_std if self.model == "white" else 0.0

    def instrument(self, rate: float = 100.0):
        """The :mod:`heavecomp.mru` unit of this MRU at ``rate`` [Hz].

        "white": ``WhiteMRU(noise_std)``; "ideal": ``WhiteMRU(0)``; "inertial": the class
        ``accuracy`` (:func:`heavecomp.mru.mru_class`) with its latency plus
        :attr:`latency` (a whole number of output periods, checked there).
        """
        from dataclasses import replace as _replace

        from heavecomp.mru import WhiteMRU, mru_class

        if self.model != "inertial":
            return WhiteMRU(self.white_noise, rate=rate)
        unit = mru_class(self.accuracy)
        return _replace(unit, rate=rate, latency=unit.latency + self.latency)

    def inertial(self, dt: float):
        """The :class:`heavecomp.mru.InertialMRU` sampled every ``dt`` [s] for the
        "inertial" model (:meth:`instrument`), None for "white" and "ideal"."""
        return self.instrument(1.0 / dt) if self.model == "inertial" else None

    def report(self, rate: float = 100.0) -> dict[str, object]:
        """The MRU as plain data, SI units in the key names (``simulate --json``'s ``mru``)."""
        out: dict[str, object] = {"model": self.model, "latency_s": self.latency}
        if self.model == "white":
            return {**out, "class": "white", "noise_std_m": self.noise_std}
        if self.model == "ideal":
            return {**out, "class": "ideal"}
        u = self.instrument(rate)
        return {**out, "class": self.accuracy,
                "accel_noise_m_per_s2_per_sqrt_hz": u.accel_noise,
                "bias_std_m_per_s2": u.bias_std, "bias_time_s": u.bias_time,
                "corner_period_s": u.corner_period, "filter_order": u.order,
                "output_latency_s": u.latency, "rate_hz": u.rate,
                "spec_abs_m": u.spec_abs, "spec_pct": 100.0 * u.spec_pct}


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


#: System.with_'s keywords that change the MRU, and the MRU field each changes
_MRU_KEYS = (("noise_std", "noise_std"), ("mru_latency", "latency"), ("mru_model", "model"),
             ("mru_accuracy", "accuracy"))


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
        """A copy with some fields changed (validated again); ``noise_std``,
        ``mru_latency``, ``mru_model`` and ``mru_accuracy`` change the MRU's."""
        mru = {k: changes.pop(key) for key, k in _MRU_KEYS if key in changes}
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
SYSTEM_FIELDS = frozenset({f.name for f in fields(System)} | {key for key, _ in _MRU_KEYS})
