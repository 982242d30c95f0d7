"""One description of a user's system: the rig (vessel, crane tip, winch, MRU, loop, controller).

A :class:`Rig` is a tree of frozen dataclasses in SI units that maps one to one to a
TOML file (read with the standard library's :mod:`tomllib`)::

    [vessel]      RAO table and crane-tip position
    [winch]       the hydraulic drive of section III (motors, drum, falls, pressures, valve)
    [mru]         the motion sensor's noise
    [loop]        dead time, controller period, plant model
    [controller]  the controller run by default

``heavecomp init rig.toml`` writes :meth:`Rig.to_toml` of the default rig, every key
commented with its unit; ``--rig FILE`` on the CLI reads it with :func:`load_rig`.
The default rig is the built-in system exactly: a run with the default file gives
the same numbers as a run without one (tested).

Every value is checked when the file is read; a bad one gets one line naming its key
path, the value, the unit and its physical range (``winch.n_motors: must be a whole
number 1..64, got 0``; the ranges, and why, are beside the fields below and in the
comments of the file ``heavecomp init`` writes); an unknown key gets a "did you mean"
hint. A number may also be written as a string with its unit (``"350 bar"``, ``"200 t"``,
``"62.5 m/min"``, ``"355 ml/rev"``; :func:`heavecomp._units.to_si`, converted once to the
field's SI unit), and a plain number that looks like a unit slip (350 for a pressure in
Pa) is refused with a "did you mean" (:data:`heavecomp._units.SLIPS`).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from heavecomp._validation import HeavecompInputError
from heavecomp.controllers import DEFAULT_CONTROLLER

__all__ = [
    "Rig",
    "VesselConfig",
    "WinchConfig",
    "MRUConfig",
    "LoopConfig",
    "ControllerChoice",
    "load_rig",
    "parse_rig",
]


def _spec(unit: str, doc: str, check: str, lo: Any = None, hi: Any = None) -> dict[str, Any]:
    """Field metadata: unit, one-line description and the check applied on reading.

    ``check`` is "range" (a number in [lo, hi]), "count" (a whole number in lo..hi),
    "point" (three numbers, ``lo`` and ``hi`` per coordinate), "choice" (one of the
    strings ``lo``), "text", "plant", "controller" or "bool"; the range is written in
    ``heavecomp init``'s comments.
    """
    return {"unit": unit, "doc": doc, "check": check, "lo": lo, "hi": hi}


def _default_tip() -> tuple[float, float, float]:
    from heavecomp.vessel import CraneVessel

    return CraneVessel.default().tip_position


#: The named RAO sources of ``vessel.raos`` (anything else is the path of a RAO CSV).
RAO_SOURCES = ("default", "parametric", "capytaine")


def _parametric_default(name: str) -> float:
    import inspect

    from heavecomp.vessel import parametric_rao

    return float(inspect.signature(parametric_rao).parameters[name].default)


def _hull_default(name: str) -> float:
    from heavecomp.hydro import BoxHull

    return next(f.default for f in fields(BoxHull) if f.name == name)


def _vf(source: str, default: Any, unit: str, doc: str, lo: float, hi: float) -> Any:
    """A [vessel] number in [lo, hi] that applies only with ``raos = source``."""
    return field(default_factory=default, metadata={
        **_spec(unit, f'(raos = "{source}") {doc}', "range", lo, hi), "raos": source})


def _pf(name: str, unit: str, doc: str, lo: float, hi: float) -> Any:
    return _vf("parametric", lambda: _parametric_default(name), unit, doc, lo, hi)


def _cf(name: str, unit: str, doc: str, lo: float, hi: float,
        default: float | None = None) -> Any:
    return _vf("capytaine", (lambda: default) if default is not None
               else (lambda: _hull_default(name)), unit, doc, lo, hi)


# The physical ranges of the rig's values, checked when a file is read (one line naming
# the key, the value and the range) and written in `heavecomp init`'s comments. Each is
# wider than any real system, by a margin, and narrow enough that a typo (a unit slip
# of 1e3 or more, 1e300, 1e-9) is caught before it reaches the arithmetic.
#: Crane tip [m]: the largest hulls are under 460 m long and 125 m wide (Pioneering
#: Spirit, 382 m x 124 m), so a tip on board lies within 500 m of midships; booms reach
#: under 200 m above the waterline; down to -50 m allows a sheave below it (moonpool).
TIP_RANGE = ((-500.0, 500.0), (-500.0, 500.0), (-50.0, 500.0))
#: Natural periods [s]: hulls range from ~3 s (a workboat's pitch) to 30-40 s (a
#: semi-submersible's heave and roll, a spar's heave); the parametric table's grid
#: (0.02-5 rad/s, periods 1.3-314 s) resolves every resonance within 2-60 s.
PERIOD_RANGE = (2.0, 60.0)
#: Damping ratios [-]: > 0 keeps a resonant RAO finite (it peaks as 1 / (2 zeta));
#: hulls have 0.02-0.5 of critical; 2 is well overdamped.
DAMPING_RANGE = (1e-3, 2.0)


@dataclass(frozen=True)
class VesselConfig:
    """The crane vessel: where its RAOs come from, and the crane tip P.

    Keys that belong to another ``raos`` than the chosen one must keep their default
    value (the file ``heavecomp init`` writes holds them all); a changed one is refused
    with a line naming it and the ``raos`` it belongs to, since it would have no effect.

    Attributes
    ----------
    raos : str
        "default" (the shipped BEM table of the default crane barge), "parametric"
        (:func:`heavecomp.vessel.parametric_rao_table` of the ``*_period``, ``*_damping``
        and ``decay_depth`` keys), "capytaine" (a BEM solve of the box hull of the
        ``length`` ... ``panel_size`` keys, :mod:`heavecomp.hydro`; needs the ``hydro``
        extra; cached on disk) or the path of a RAO CSV
        (:func:`heavecomp.vessel.load_rao_csv`), relative to the rig file.
    tip_position : tuple of float
        Crane tip P = (x, y, z) in the body frame [m] (x forward, y to port, z up, origin
        midships on the waterline).
    heave_period, roll_period, pitch_period : float
        Natural periods of the parametric vessel [s], > 0.
    heave_damping, roll_damping, pitch_damping : float
        Its damping ratios [-], > 0.
    decay_depth : float
        Its exp(-k d) excitation decay depth [m], >= 0 (0: none; parametric_rao's ``draft``).
    length, beam, draft, kg : float
        The capytaine box hull: waterline length, beam, draft, centre of gravity above
        the keel [m] (:class:`heavecomp.hydro.BoxHull`).
    roll_gyration, pitch_gyration, yaw_gyration : float
        Its radii of gyration about G [m].
    viscous_roll_damping : float
        Its added viscous roll damping, fraction of critical [-], in [0, 1].
    panel_size : float
        Its hull and lid panel size [m] (the shipped table used 1.25 m; 2 m solves the
        default barge's 84 frequencies x 13 headings in a few minutes on 2 cores).
    """

    raos: str = field(default="default", metadata=_spec(
        "-", "RAO source: \"default\", \"parametric\", \"capytaine\" or the path of a RAO"
        " CSV (relative to this file)", "text"))
    tip_position: tuple[float, float, float] = field(default_factory=_default_tip, metadata=_spec(
        "m", "crane tip P = [x, y, z], body frame: x forward, y to port, z up", "point",
        tuple(lo for lo, _ in TIP_RANGE), tuple(hi for _, hi in TIP_RANGE)))
    heave_period: float = _pf("heave_period", "s", "heave natural period", *PERIOD_RANGE)
    roll_period: float = _pf("roll_period", "s", "roll natural period", *PERIOD_RANGE)
    pitch_period: float = _pf("pitch_period", "s", "pitch natural period", *PERIOD_RANGE)
    heave_damping: float = _pf("heave_damping", "-", "heave damping ratio", *DAMPING_RANGE)
    roll_damping: float = _pf("roll_damping", "-", "roll damping ratio", *DAMPING_RANGE)
    pitch_damping: float = _pf("pitch_damping", "-", "pitch damping ratio", *DAMPING_RANGE)
    # about the draft: ships 2-25 m, semi-submersibles ~30 m, spars ~200 m
    decay_depth: float = _vf("parametric", lambda: _parametric_default("draft"), "m",
                             "depth of the exp(-k d) excitation decay (0: none)", 0.0, 250.0)
    # the box hull: from a 5 m workboat to beyond the longest (458 m) and widest (124 m)
    # hulls and the deepest box drafts (semi-submersibles, ~30 m)
    length: float = _cf("length", "m", "box hull waterline length", 5.0, 500.0)
    beam: float = _cf("beam", "m", "box hull beam", 2.0, 150.0)
    draft: float = _cf("draft", "m", "box hull draft", 0.3, 50.0)
    # G within the hull's height and a little above (deck cargo); stability checked too
    kg: float = _cf("kg", "m", "centre of gravity above the keel", 0.0, 100.0)
    # a radius of gyration is at most about half the hull's length (L/2 <= 250 m)
    roll_gyration: float = _cf("roll_gyration", "m", "roll radius of gyration about G",
                               0.1, 250.0)
    pitch_gyration: float = _cf("pitch_gyration", "m", "pitch radius of gyration about G",
                                0.1, 250.0)
    yaw_gyration: float = _cf("yaw_gyration", "m", "yaw radius of gyration about G",
                              0.1, 250.0)
    viscous_roll_damping: float = _cf("viscous_roll_damping", "-",
                                      "added viscous roll damping, fraction of critical",
                                      0.0, 1.0)
    # finer than 5 cm resolves nothing a hull has (and the panel count is capped); a
    # panel over 50 m does not fit the smallest hull
    panel_size: float = _cf("panel_size", "m", "hull and lid panel size (BEM mesh)",
                            0.05, 50.0, default=2.0)

    def __post_init__(self) -> None:
        source = self.raos if self.raos in RAO_SOURCES else "path"
        for f in fields(self):
            owner = f.metadata.get("raos")
            if owner is None or owner == source:
                continue
            value, default = getattr(self, f.name), f.default_factory()  # type: ignore[misc]
            if value != default:
                unit = "" if f.metadata["unit"] == "-" else f" {f.metadata['unit']}"
                raise HeavecompInputError(
                    f'vessel.{f.name}: applies only with raos = "{owner}" (here raos ='
                    f' "{self.raos}"), got {value!r}{unit}; remove the key or keep its default'
                    f" {default!r}{unit}")
        if source == "capytaine":
            self.box_hull()  # its checks now (stability, panel count)

    def parametric(self) -> dict[str, float]:
        """The keywords of :func:`heavecomp.vessel.parametric_rao` these keys give."""
        names = ("heave_period", "roll_period", "pitch_period", "heave_damping",
                 "roll_damping", "pitch_damping")
        return {**{n: getattr(self, n) for n in names}, "draft": self.decay_depth}

    def box_hull(self) -> Any:
        """The :class:`heavecomp.hydro.BoxHull` of the capytaine keys (one line if unstable)."""
        import re

        from heavecomp.hydro import BoxHull

        names = ("length", "beam", "draft", "kg", "roll_gyration", "pitch_gyration",
                 "yaw_gyration", "viscous_roll_damping", "panel_size")
        try:
            return BoxHull(**{n: getattr(self, n) for n in names},
                           lid_panel_size=self.panel_size)
        except HeavecompInputError as exc:
            m = re.match(r"^(\w+) \[[^\]]*\] (must .*)$", str(exc))
            raise HeavecompInputError(
                f"vessel.{m.group(1)}: {m.group(2)}" if m else f"vessel: {exc}") from None

    def rao_path(self, folder: Path | None = None) -> Path:
        """The RAO CSV that ``raos`` names, a relative path taken from ``folder``."""
        path = Path(self.raos)
        return folder / path if folder is not None and not path.is_absolute() else path

    def rao_table(self, folder: Path | None = None) -> Any:
        """The :class:`heavecomp.vessel.RAOTable` of ``raos`` (None for "default").

        Parameters
        ----------
        folder : pathlib.Path, optional
            Where a relative RAO CSV path is taken from (the rig file's folder).
        """
        if self.raos == "default":
            return None
        if self.raos == "parametric":
            from heavecomp.vessel import parametric_rao_table

            return parametric_rao_table(**self.parametric())
        if self.raos == "capytaine":
            from heavecomp.hydro import box_hull_raos, require_capytaine

            require_capytaine()
            return box_hull_raos(self.box_hull())
        from heavecomp._validation import require_path
        from heavecomp.vessel import load_rao_csv

        path = require_path("the RAO CSV", self.rao_path(folder))  # not OSError: one line
        if not path.exists() and not path.suffix:
            close = difflib.get_close_matches(self.raos, RAO_SOURCES, n=1, cutoff=0.6)
            raise HeavecompInputError(
                "vessel.raos: must be \"default\", \"parametric\", \"capytaine\" or the path"
                f" of a RAO CSV, got {self.raos!r} (no such file)"
                + (f"; did you mean {close[0]!r}?" if close else ""))
        return load_rao_csv(path)


def _w(name: str) -> Any:
    """A HydraulicWinch (or WinchSpec) default."""
    from heavecomp.hydraulics import HydraulicWinch, WinchSpec

    if name in {f.name for f in fields(WinchSpec)}:
        return getattr(WinchSpec(), name)
    return getattr(HydraulicWinch(), name)


def _wf(name: str, unit: str, doc: str, lo: float, hi: float, check: str = "range") -> Any:
    return field(default_factory=lambda: _w(name), metadata=_spec(unit, doc, check, lo, hi))


@dataclass(frozen=True)
class WinchConfig:
    """The valve-controlled hydraulic winch (:class:`heavecomp.hydraulics.HydraulicWinch`).

    The fields are those of :class:`~heavecomp.hydraulics.HydraulicWinch` and its
    :class:`~heavecomp.hydraulics.WinchSpec`, in the same SI units; the gear ratio
    follows from them (the motors' top speed gives ``max_speed`` at the hook).
    """

    # the tip's heave in the worst sea (Hs 30 m: crests to troughs ~55 m) fits in +-50 m;
    # under 10 cm there is nothing to compensate
    stroke: float = _wf("stroke", "m", "compensation travel either way (end stop)", 0.1, 50.0)
    # the largest cranes lift ~20 000 t (Sleipnir: 2 x 10 000 t); 50 000 t is above
    # every lift system (Pioneering Spirit's topsides lift, 48 000 t)
    rated_load: float = _wf("rated_load", "kg", "rated working load", 1.0, 5e7)
    # AHC winches run 1-3 m/s; the worst sea's tip heave speed is ~6 m/s
    max_speed: float = _wf("max_speed", "m/s", "top compensation speed at the hook", 0.01, 20.0)
    # 0.06 ml/rev (below any motor) to 630 l/rev (above the largest radial-piston ones)
    motor_displacement: float = _wf("motor_displacement", "m^3/rad",
                                    "displacement of one motor (355 ml/rev = 5.65e-5)",
                                    1e-8, 0.1)
    # 1 rpm (a low-speed motor at a crawl) to 14 000 rpm (piston motors stop near 5000)
    max_motor_speed: float = _wf("max_motor_speed", "rad/s", "top motor shaft speed",
                                 0.1, 1500.0)
    # a drum carries a few motors to a few dozen; a block a few dozen falls
    n_motors: int = _wf("n_motors", "-", "identical motors on the drum", 1, 64, "count")
    # the largest winch drums are 2-3 m in radius
    drum_radius: float = _wf("drum_radius", "m", "drum radius at the rope centre line",
                             0.05, 10.0)
    n_falls: int = _wf("n_falls", "-", "rope falls between crane tip and hook", 1, 64, "count")
    load_mass: float = _wf("load_mass", "kg", "mass of the load on the hook", 1.0, 5e7)
    # 1 bar to 1000 bar: industrial hydraulics run at 100-420 bar, the highest at ~700
    supply_pressure: float = _wf("supply_pressure", "Pa", "supply pressure p_s (350 bar = 3.5e7)",
                                 1e5, 1e8)
    relief_pressure: float = _wf("relief_pressure", "Pa",
                                 "cross-port relief valves' cracking pressure", 1e5, 1e8)
    # aerated oil in hoses ~0.1 GPa to oil (1.5-1.8 GPa) or water (2.2 GPa) in steel
    bulk_modulus: float = _wf("bulk_modulus", "Pa", "effective bulk modulus of oil and lines",
                              1e7, 3e9)
    # 1 ml to 1000 l of oil per motor
    chamber_volume: float = _wf("chamber_volume", "m^3",
                                "volume of both motor chambers and lines, per motor", 1e-6, 1.0)
    # the largest low-speed motors' rotors are ~100 kg m^2; a 500 t drum of 10 m radius
    # (far above any) is 5e7 kg m^2
    motor_inertia: float = _wf("motor_inertia", "kg m^2", "inertia of one motor shaft",
                               1e-6, 1e4)
    drum_inertia: float = _wf("drum_inertia", "kg m^2", "drum, rope and gearbox output",
                              0.0, 1e8)
    # at 1 rad/s, 1e6 N m s/rad brakes with the torque of the largest motors
    viscous_damping: float = _wf("viscous_damping", "N m s/rad",
                                 "viscous damping per motor, at the shaft", 0.0, 1e6)
    # 1e-8 m^3/(s Pa) leaks 350 l/s at 350 bar, more than any drive delivers
    motor_leakage: float = _wf("motor_leakage", "m^3/(s Pa)",
                               "cross-port leakage of one motor", 0.0, 1e-8)
    valve_leakage: float = _wf("valve_leakage", "m^3/(s Pa)",
                               "valve lands' leakage at null, per motor", 0.0, 1e-8)
    # the fastest servo valves lag ~0.5 ms, proportional valves up to ~0.2 s
    valve_time_constant: float = _wf("valve_time_constant", "s", "servo valve spool lag",
                                     1e-4, 2.0)
    # mineral oils 850-900, water glycols ~1080, phosphate esters ~1150 kg/m^3
    oil_density: float = _wf("oil_density", "kg/m^3", "oil density", 500.0, 1500.0)

    def hydraulic_winch(self) -> Any:
        """The :class:`heavecomp.hydraulics.HydraulicWinch` of these values."""
        from heavecomp.hydraulics import HydraulicWinch, WinchSpec

        spec_names = {f.name for f in fields(WinchSpec)}
        spec = WinchSpec(**{k: getattr(self, k) for k in spec_names if hasattr(self, k)})
        rest = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in spec_names}
        return HydraulicWinch(spec=spec, **rest)


def _system_default(name: str) -> Any:
    """A default of :class:`heavecomp.system.System` (``noise_std``, ``mru_latency``,
    ``mru_model``, ``mru_accuracy``: of its MRU)."""
    from heavecomp.system import MRU, System

    mru = {"noise_std": "noise_std", "mru_latency": "latency", "mru_model": "model",
           "mru_accuracy": "accuracy"}
    if name in mru:
        return getattr(MRU(), mru[name])
    return getattr(System(), name)


@dataclass(frozen=True)
class MRUConfig:
    """The motion reference unit (MRU) on the crane tip.

    Attributes
    ----------
    noise_std : float
        Standard deviation of its white measurement noise on each sample [m] (0 allowed).
    rate : float
        Sample rate [Hz]; the controller takes every sample, so it must equal
        1 / ``loop.period``.
    latency : float
        The MRU's output lags the motion by this much [s] (its filters and link); the
        predictors forecast ``loop.dead_time`` + latency ahead.
    model : str
        "white" (AHC-Bench v2's white noise of ``noise_std``), "inertial" (an MRU built
        like the instrument, :mod:`heavecomp.mru`) or "ideal" (no error).
    accuracy : str
        The inertial MRU's class: "5cm-5pct" or "2cm-2pct" (real-time heave error "5 cm
        or 5 %" / "2 cm or 2 %").
    """

    noise_std: float = field(default_factory=lambda: _system_default("noise_std"),
                             metadata=_spec("m", "white noise std on each sample (0 allowed)",
                                            "range", 0.0, 5.0))  # 5 m hides any sea
    rate: float = field(default_factory=lambda: 1.0 / _system_default("dt"),
                        metadata=_spec("Hz", "sample rate; must equal 1 / loop.period",
                                       "range", 10.0, 1e4))  # 1 / loop.period's range
    latency: float = field(default_factory=lambda: _system_default("mru_latency"),
                           metadata=_spec("s", "output lag of the MRU (filters, link)",
                                          "range", 0.0, 2.0))
    model: str = field(default_factory=lambda: _system_default("mru_model"),
                       metadata=_spec("-", "white noise (AHC-Bench v2), an inertial MRU"
                                      " built like the instrument, or ideal", "choice",
                                      ("white", "inertial", "ideal")))
    accuracy: str = field(default_factory=lambda: _system_default("mru_accuracy"),
                          metadata=_spec("-", "the inertial MRU's class: real-time heave"
                                         " error 5 cm or 5 %, 2 cm or 2 %", "choice",
                                         ("5cm-5pct", "2cm-2pct")))


@dataclass(frozen=True)
class LoopConfig:
    """The control loop: dead time, period and the true plant's model.

    Attributes
    ----------
    dead_time : float
        Loop dead time tau (sensor, network, valve electronics) [s].
    period : float
        Controller period [s].
    plant : str
        True drive: "orifice" (the default, AHC-Bench v2) or "linear" (the paper's eq. 1-4).
    plant_step : float
        Longest integration step of the plant [s] (<= 1 ms resolves every limit).
    end_stop : bool
        Whether the hard end stop at +-stroke acts.
    """

    dead_time: float = field(default_factory=lambda: _system_default("delay"),
                             metadata=_spec("s", "loop dead time tau", "range", 0.0, 5.0))
    period: float = field(default_factory=lambda: _system_default("dt"),
                          metadata=_spec("s", "controller period", "range", 1e-4, 0.1))
    plant: str = field(default="orifice", metadata=_spec(
        "-", "true drive: \"orifice\" (AHC-Bench v2) or \"linear\" (paper's eq. 1-4)", "plant"))
    plant_step: float = field(default_factory=lambda: _system_default("plant_step"),
                              metadata=_spec("s", "longest plant integration step",
                                             "range", 1e-6, 0.1))
    end_stop: bool = field(default=True, metadata=_spec(
        "-", "whether the hard end stop at +-stroke acts", "bool"))


@dataclass(frozen=True)
class ControllerChoice:
    """The controller a run uses when the command line names none, and its settings.

    Attributes
    ----------
    name : str
        A name of :data:`heavecomp.controllers.CONTROLLERS` (default
        :data:`heavecomp.controllers.DEFAULT_CONTROLLER`, as ``heavecomp live``'s).
    ramp : float
        Fade-in/out time of the compensation [s], for whichever controller runs.
    stroke_margin : float
        Distance before the stroke limit over which the guard slows the hook [m].
    """

    name: str = field(default=DEFAULT_CONTROLLER, metadata=_spec(
        "-", "controller run by default (heavecomp simulate --help lists them)", "controller"))
    # one controller period at 100 Hz to 10 minutes (a run of AHC-Bench is 700 s)
    ramp: float = field(default_factory=lambda: _controller_default("ramp"), metadata=_spec(
        "s", "fade-in/out time of the compensation (simulate, live)", "range", 0.01, 600.0))
    # 1 mm to the longest stroke (winch.stroke's range)
    stroke_margin: float = field(
        default_factory=lambda: _controller_default("stroke_margin"), metadata=_spec(
            "m", "the guard slows the hook over this distance before the end stop"
            " (simulate, live)", "range", 1e-3, 50.0))

    def spec(self, name: str | None = None) -> Any:
        """The :class:`heavecomp.controllers.ControllerSpec` to run: the preset ``name``
        (default: this section's) with this section's fade and stroke margin (the
        preset itself where they are its own)."""
        from heavecomp.controllers import controller_config

        preset = controller_config(self.name if name is None else name)
        if (preset.ramp, preset.stroke_margin) == (self.ramp, self.stroke_margin):
            return preset
        return preset.with_(ramp=self.ramp, stroke_margin=self.stroke_margin)


def _controller_default(name: str) -> Any:
    from heavecomp.controllers import ControllerSpec

    return next(f.default for f in fields(ControllerSpec) if f.name == name)


@dataclass(frozen=True)
class Rig:
    """A user's whole system (see the module docstring); :meth:`default` is the built-in one."""

    vessel: VesselConfig = field(default_factory=VesselConfig)
    winch: WinchConfig = field(default_factory=WinchConfig)
    mru: MRUConfig = field(default_factory=MRUConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)
    controller: ControllerChoice = field(default_factory=ControllerChoice)
    source: str = field(default="", compare=False)
    """Where the rig came from (a file path, or "" for the built-in one)."""

    @classmethod
    def default(cls) -> Rig:
        """The built-in rig: the default crane barge, drive, MRU and loop of AHC-Bench v2."""
        return cls()

    # -- to the library's objects --------------------------------------------------------
    def crane_vessel(self) -> Any:
        """The :class:`heavecomp.vessel.CraneVessel`, or None for the built-in one.

        ``vessel.raos = "capytaine"`` solves the hull here (or reads it from the disk cache
        of :mod:`heavecomp.hydro`); a parametric or BEM vessel keeps the default barge's
        particulars but for the hull's own dimensions and mass.
        """
        from heavecomp.vessel import CraneVessel

        v = self.vessel
        default = CraneVessel.default()
        if v.raos == "default" and tuple(v.tip_position) == default.tip_position:
            return None
        out = replace(default, tip_position=tuple(v.tip_position))
        if v.raos == "default":
            return out
        folder = Path(self.source).parent if self.source else None
        table = v.rao_table(folder)
        if v.raos == "parametric":
            return replace(out, name="parametric vessel", raos=table)
        if v.raos == "capytaine":
            hull = v.box_hull()
            return replace(out, name="capytaine box hull", length=hull.length, beam=hull.beam,
                           draft=hull.draft, mass=hull.mass(), raos=table)
        return replace(out, name=str(v.rao_path(folder)), raos=table)

    def system(self) -> Any:
        """The :class:`heavecomp.system.System` this rig describes: its drive, vessel, MRU
        and loop (a rigid rope and an ideal supply)."""
        from heavecomp.system import MRU, System

        return System(
            winch=self.winch.hydraulic_winch(), vessel=self.crane_vessel(),
            mru=MRU(noise_std=self.mru.noise_std, latency=self.mru.latency,
                    model=self.mru.model, accuracy=self.mru.accuracy),
            delay=self.loop.dead_time, dt=self.loop.period, plant_kind=self.loop.plant,
            plant_step=self.loop.plant_step, end_stop=self.loop.end_stop)

    def warnings(self) -> tuple[str, ...]:
        """What in this rig runs, but outside what it is rated for (one line each, for
        stderr and a run's JSON ``warnings``): a load above the rated one."""
        w = self.winch
        out = []
        if w.load_mass > w.rated_load:
            out.append(f"winch.load_mass: the load, {w.load_mass / 1e3:.4g} t, is above the"
                       f" rig's rated load, {w.rated_load / 1e3:.4g} t (winch.rated_load): the"
                       " run is outside what the drive is designed for")
        return tuple(out)

    def summary(self) -> dict[str, Any]:
        """The rig's values as plain data (for a run's JSON)."""
        out: dict[str, Any] = {"source": self.source or "built-in"}
        for sec in _SECTIONS:
            obj = getattr(self, sec)
            out[sec] = {f.name: (list(v) if isinstance(v := getattr(obj, f.name), tuple) else v)
                        for f in fields(obj)}
        return out

    # -- TOML --------------------------------------------------------------------------
    def to_toml(self) -> str:
        """This rig as TOML, every key commented with its unit (read back by :func:`parse_rig`)."""
        lines = [
            "# heavecomp rig: one description of the system (heavecomp init writes this).",
            "# All values in SI units, as commented. Read by `heavecomp ... --rig FILE`.",
            "# A number may also be a string with its unit (converted once, with pint):",
            '# "350 bar", "200 t", "62.5 m/min", "355 ml/rev", "2000 rpm", "45 m", "0.5 s".',
            "# A plain number in a unit slip (supply_pressure = 350 meant as bar) is refused.",
            "# Each comment ends with the key's physical range; a value outside it is refused.",
            "",
        ]
        for sec in _SECTIONS:
            obj = getattr(self, sec)
            lines.append(f"[{sec}]")
            for f in fields(obj):
                md = f.metadata
                allowed = _allowed(md)
                lines.append(f"{f.name} = {_toml_value(getattr(obj, f.name))}"
                             f"  # [{md['unit']}]{_unit_string(f.name, getattr(obj, f.name))}"
                             f" {md['doc']}"
                             + (f"; {allowed}" if allowed else ""))
            if sec == "winch":
                w = self.winch.hydraulic_winch()
                lines.append(f"# derived from the values above (not read): gear ratio"
                             f" {w.gear_ratio:.4g}, holding pressure"
                             f" {abs(w.holding_pressure) / 1e5:.1f} bar"
                             f" ({abs(w.holding_pressure) / w.supply_pressure:.3f} of supply)")
            lines.append("")
        return "\n".join(lines)


_SECTIONS = ("vessel", "winch", "mru", "loop", "controller")
_SECTION_TYPES = {"vessel": VesselConfig, "winch": WinchConfig, "mru": MRUConfig,
                  "loop": LoopConfig, "controller": ControllerChoice}


def _toml_value(v: Any) -> str:
    import json

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, tuple | list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return json.dumps(str(v))  # a TOML basic string


def _allowed(md: dict[str, Any]) -> str:
    """A key's allowed values, for messages and comments ("in [0.1, 50]", "1..64")."""
    check, lo, hi = md["check"], md["lo"], md["hi"]
    if check == "range":
        return f"in [{lo:g}, {hi:g}]"
    if check == "count":
        return f"{lo}..{hi}"
    if check == "choice":
        return "one of " + ", ".join(f'"{c}"' for c in lo)
    if check == "point":
        return ", ".join(f"{c} in [{a:g}, {b:g}]" for c, a, b in zip("xyz", lo, hi, strict=True))
    return ""


def _is_number(x: Any) -> bool:
    """A TOML number (not a bool), finite (an int of any size is)."""
    return (isinstance(x, int) and not isinstance(x, bool)) or (
        isinstance(x, float) and math.isfinite(x))


def _unit_string(name: str, value: Any) -> str:
    """`` (or "350 bar")``: the key's value in its everyday unit, for ``init``'s comments
    ("" for a key without one, :data:`heavecomp._units.SLIPS`)."""
    from heavecomp._units import SLIPS, short

    slip = SLIPS.get(name)
    if slip is None or not _is_number(value):
        return ""
    return f' (or "{short(value / slip.factor)} {slip.unit}")'


def _si_text(value: Any) -> str:
    """A converted value for a message: 3.5e7, or [x, y, z]."""
    from heavecomp._units import short

    if isinstance(value, list | tuple):
        return "[" + ", ".join(short(float(x)) if _is_number(x) else repr(x)
                               for x in value) + "]"
    return short(float(value))


def _hint(key: str, options: list[str]) -> str:
    close = difflib.get_close_matches(key, options, n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else f"; known keys: {', '.join(options)}"


def _check(path: str, value: Any, md: dict[str, Any]) -> Any:
    """One value of the file, checked; returns it in the field's type."""
    unit = "" if md["unit"] in ("-", "") else f" {md['unit']}"
    check = md["check"]

    raw = value  # as written (a string with a unit is converted below)

    def bad(what: str) -> HeavecompInputError:
        from heavecomp._validation import quote

        si = "" if raw is value else f" ({_si_text(value)}{unit})"
        return HeavecompInputError(f"{path}: must be {what}, got {quote(raw)}{si}")

    if check in ("text", "plant", "controller"):
        if not isinstance(value, str) or not value:
            raise bad("a non-empty string")
        if check == "plant" and value not in ("orifice", "linear"):
            raise bad('"orifice" or "linear"')
        if check == "controller":
            from heavecomp.controllers import CONTROLLERS

            if value not in CONTROLLERS:
                raise bad("one of " + ", ".join(CONTROLLERS))
        return value
    if check == "choice":
        if not isinstance(value, str) or value not in md["lo"]:
            raise bad(_allowed(md))
        return value
    if check == "bool":
        if not isinstance(value, bool):
            raise bad("true or false")
        return value
    if check == "count":
        if (isinstance(value, bool) or not isinstance(value, int)
                or not md["lo"] <= value <= md["hi"]):
            raise bad(f"a whole number {_allowed(md)}")
        return value
    # numbers are compared before float() (a TOML integer may have any number of digits)
    if isinstance(value, str) and check == "range" and md["unit"] not in ("-", ""):
        from heavecomp._units import to_si

        value = to_si(path, value, md["unit"])  # "350 bar": SI, then checked as a number
    elif check == "point" and isinstance(value, list) and any(isinstance(x, str)
                                                               for x in value):
        from heavecomp._units import to_si

        value = [to_si(f"{path}[{i}]", x, md["unit"]) if isinstance(x, str) else x
                 for i, x in enumerate(value)]
    elif check == "range" and _is_number(value) and abs(value) < 1e300:  # (a float)
        from heavecomp._units import unit_slip

        slip = unit_slip(path, path.rpartition(".")[2], float(value), md["unit"], md["lo"],
                         md["hi"])
        if slip is not None:
            raise slip
    if check == "point":
        if (not isinstance(value, list) or len(value) != 3
                or not all(_is_number(x) for x in value)):
            raise bad(f"[x, y, z] in{unit}, three finite numbers")
        if not all(a <= x <= b for x, a, b in zip(value, md["lo"], md["hi"], strict=True)):
            raise bad(f"[x, y, z] in{unit} with {_allowed(md)}")
        return tuple(float(x) for x in value)
    if not _is_number(value):
        raise bad("a finite number" + (f" in{unit}" if unit else ""))
    if not md["lo"] <= value <= md["hi"]:
        raise bad(f"{_allowed(md)}{unit}")
    return float(value)


def parse_rig(data: dict[str, Any], source: str = "") -> Rig:
    """A :class:`Rig` from the parsed TOML ``data`` (missing keys keep their defaults).

    Raises
    ------
    HeavecompInputError
        One line naming the key path: an unknown section or key (with a hint), a value
        of the wrong type or out of range, or values that do not make a drive together.
    """
    if not isinstance(data, dict):
        raise HeavecompInputError("a rig file holds TOML tables [vessel], [winch], ...")
    for sec in data:
        if sec not in _SECTION_TYPES:
            raise HeavecompInputError(f"unknown section [{sec}]{_hint(sec, list(_SECTIONS))}")
    parts: dict[str, Any] = {}
    for sec, cls in _SECTION_TYPES.items():
        table = data.get(sec, {})
        if not isinstance(table, dict):
            raise HeavecompInputError(f"{sec}: must be a table [{sec}], got {table!r}")
        known = {f.name: f for f in fields(cls)}
        for key in table:
            if key not in known:
                raise HeavecompInputError(f"{sec}.{key}: unknown key{_hint(key, list(known))}")
        values = {k: _check(f"{sec}.{k}", v, known[k].metadata) for k, v in table.items()}
        parts[sec] = cls(**values)
    rig = Rig(**parts, source=source)
    if not math.isclose(rig.mru.rate * rig.loop.period, 1.0, rel_tol=1e-9):
        raise HeavecompInputError(
            f"mru.rate: must equal 1 / loop.period = {1.0 / rig.loop.period:g} Hz (the"
            f" controller takes every MRU sample), got {rig.mru.rate!r}")
    try:  # the values together: relief above supply, the load within the drive's reach, ...
        winch = rig.winch.hydraulic_winch()
    except HeavecompInputError as exc:
        raise HeavecompInputError(_winch_message(str(exc))) from None
    if rig.winch.max_speed <= winch.operating_speed:
        raise HeavecompInputError(
            f"winch.max_speed: must be > {winch.operating_speed:g} m/s (the speed at which the"
            f" linear model is taken), got {rig.winch.max_speed!r}")
    if rig.vessel.raos == "capytaine":  # the extra checked now; solved when the run starts
        from heavecomp.hydro import require_capytaine

        require_capytaine()
    elif rig.vessel.raos != "default":
        try:  # the RAO file read now: one line if it is missing or bad
            rig.crane_vessel()
        except HeavecompInputError as exc:
            raise HeavecompInputError(f"vessel.raos: {exc}") from None
    return rig


def _winch_message(message: str) -> str:
    """A drive's own check, worded with the rig's key path (``winch.relief_pressure: ...``)."""
    import re

    m = re.match(r"^(\w+)( \[[^\]]*\])? (must .*)$", message)
    names = {f.name for f in fields(WinchConfig)}
    if m and m.group(1) in names:
        unit = f" (unit{m.group(2)})" if m.group(2) else ""
        return f"winch.{m.group(1)}: {m.group(3)}{unit}"
    return f"winch: {message}"


def load_rig(path: Path | str) -> Rig:
    """Read a rig TOML file (:func:`parse_rig`); one clear line for a missing or bad file."""
    from heavecomp._toml import load_toml

    return load_toml(path, "rig", "rig.toml", f"write one with `heavecomp init {path}`",
                     lambda data, source: parse_rig(data, source=source))
