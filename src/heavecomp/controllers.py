"""The controllers heavecomp can build: specifications made of objects, and named presets.

A :class:`ControllerSpec` says what a controller is made of, as objects:

- its reference source, one of :class:`MeasuredReference` (the MRU sample, or its
  filtered derivative in speed mode), :class:`ARReference` (section 4.4: AR
  prediction tau ahead, with its order limit, decimation and optional Kalman
  prefilter), :class:`KalmanReference` (a Kalman predictor on a multi-mode model of
  the spectrum fitted to the training data), :class:`OracleReference` (the true
  future: the bound) and :class:`WienerReference` (the Wiener forecast on the true
  spectrum: a simulation-only comparison). Each knows what it needs (the true
  future, a synthetic sea's spectrum, a Kalman filter), so that no other module
  chooses by the source's name;
- the Smith predictor (section 4.3), feedforward, robust detuning;
- online gain adaptation (:class:`GainAdaptation`, or None);
- the fade time and the stroke guard's margin.

:data:`CONTROLLERS` holds the nine named presets, weakest to strongest. Everything
that lists controllers derives from it, through :func:`names` and the presets' tags
(:data:`TAGS`): the CLI's choices and help texts, AHC-Bench's set (``names("paper")``),
what ``reproduce`` and ``bench`` report (``names("bench")``), what the studies compare
by default (``names("study")``), the live-capable set (:data:`LIVE_CONTROLLERS`:
``names("live")``, those that need no true future), ``compare``'s columns (all of
them), the rig file's check and the README's table. :data:`DEFAULT_CONTROLLER` is the
one a user gets without naming one (``simulate``'s rig default, ``live``). A spec of
your own goes wherever a name does (``heavecomp.simulate(..., controller=spec)``).
This module imports no numerics, so that the command line's ``--help`` stays fast.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import ClassVar

from heavecomp._validation import (
    HeavecompInputError,
    require_choice,
    require_positive,
    require_range,
)

__all__ = ["ControllerSpec", "ControllerConfig", "CONTROLLERS", "LIVE_CONTROLLERS",
           "DEFAULT_CONTROLLER", "TAGS", "DERIVED_TAGS", "names",
           "REFERENCES", "controller_config", "MeasuredReference", "ARReference",
           "KalmanReference", "OracleReference", "WienerReference", "GainAdaptation",
           "ReferenceSource", "FALLBACK_RULE"]

#: The tags a preset declares (:attr:`ControllerSpec.tags`): tag -> which list it is.
TAGS: dict[str, str] = {
    "paper": "the paper's four controllers, AHC-Bench's set (pid, pid-smith, pid-smith-ar and"
             " the oracle as the bound; heavecomp.scenarios.AHC_BENCH.controllers)",
    "bench": "what `heavecomp reproduce` (Tables 1-2) and `heavecomp bench` report: the"
             " paper's four and the recommended one",
    "study": "what the studies compare by default (`heavecomp operability`, the robustness"
             " table of `heavecomp compare`, the campaign and spectral benchmarks): the"
             " paper's scheme and the recommended one",
}
#: The tags no preset declares: each follows from the reference source
#: (:meth:`ControllerSpec.has`).
DERIVED_TAGS: dict[str, str] = {
    "live": "can run a winch: needs no true future (heavecomp live)",
    "simulation-only": "needs the true future or the true spectrum (a bound or a comparison"
                       " that only a simulation can run)",
}

# codes of the reference sources in the compiled law (heavecomp.control.law)
REF_MEASURED, REF_AR, REF_PREVIEW, REF_KALMAN = 0, 1, 2, 3


@dataclass(frozen=True, kw_only=True)
class MeasuredReference:
    """The MRU's crane-tip displacement itself (displacement mode), or its filtered
    derivative (speed mode): no prediction."""

    kind: ClassVar[str] = "measured"
    code: ClassVar[int] = REF_MEASURED
    needs_future: ClassVar[bool] = False
    needs_sea: ClassVar[bool] = False
    min_training: ClassVar[float] = 0.0

    def uses_kalman(self, speed: bool) -> bool:
        """Whether a Kalman filter runs on the MRU samples in this mode."""
        return False

    def fallback(self, speed: bool) -> None:
        """The simpler source used if this one cannot be trained: none (nothing to fit)."""
        return None

    def label(self, speed: bool) -> str:
        """Short name of the source as it runs in this mode (for ``fallback`` notes)."""
        return self.kind


@dataclass(frozen=True, kw_only=True)
class ARReference:
    """The AR extremely short-term forecast tau ahead (section 4.4).

    Attributes
    ----------
    max_order : int
        Largest AR order AIC may choose (eq. 27) [-].
    decimation : int
        MRU samples per AR sample (block means): 10 is 10 Hz at the 100 Hz MRU rate.
    prefilter : bool or str
        Feed the AR model the Kalman-filtered crane-tip motion (all MRU samples,
        model fitted to the training data) instead of the raw MRU; "speed" or
        "displacement": only in that mode.
    """

    kind: ClassVar[str] = "ar"
    code: ClassVar[int] = REF_AR
    needs_future: ClassVar[bool] = False
    needs_sea: ClassVar[bool] = False
    min_training: ClassVar[float] = 2.0  # 8 AR samples at least, more for a useful order
    max_order: int = 40
    decimation: int = 10
    prefilter: bool | str = False

    def __post_init__(self) -> None:
        require_range("max_order", self.max_order, 1, 500)
        require_range("decimation", self.decimation, 1, 1000)
        if not isinstance(self.prefilter, bool):
            require_choice("prefilter", self.prefilter, ("speed", "displacement"))

    def prefilters(self, speed: bool) -> bool:
        """Whether the AR takes the Kalman-filtered motion in this mode."""
        if isinstance(self.prefilter, bool):
            return self.prefilter
        return self.prefilter == ("speed" if speed else "displacement")

    def uses_kalman(self, speed: bool) -> bool:
        """Whether a Kalman filter runs on the MRU samples in this mode."""
        return self.prefilters(speed)

    def fallback(self, speed: bool) -> ARReference | MeasuredReference:
        """The simpler source used if this one cannot be trained (see :data:`FALLBACK_RULE`):
        the same AR on the raw MRU samples if it prefilters in this mode, else the
        measured reference."""
        if self.prefilters(speed):
            return replace(self, prefilter=False)
        return MeasuredReference()

    def label(self, speed: bool) -> str:
        """Short name of the source as it runs in this mode (for ``fallback`` notes)."""
        return "ar (Kalman-prefiltered)" if self.prefilters(speed) else self.kind


@dataclass(frozen=True, kw_only=True)
class KalmanReference:
    """The Kalman predictor's preview tau ahead, on a multi-mode model of the spectrum
    fitted to the training data (:mod:`heavecomp.predict.modal`)."""

    kind: ClassVar[str] = "kalman"
    code: ClassVar[int] = REF_KALMAN
    needs_future: ClassVar[bool] = False
    needs_sea: ClassVar[bool] = False
    min_training: ClassVar[float] = 10.0  # a spectrum: a few wave periods

    def uses_kalman(self, speed: bool) -> bool:
        """Whether a Kalman filter runs on the MRU samples in this mode."""
        return True

    def fallback(self, speed: bool) -> ARReference:
        """The simpler source used if the modal model cannot be fitted (see
        :data:`FALLBACK_RULE`): the paper's AR (AIC order, RLS; section 4.4)."""
        return ARReference()

    def label(self, speed: bool) -> str:
        """Short name of the source as it runs in this mode (for ``fallback`` notes)."""
        return self.kind


@dataclass(frozen=True, kw_only=True)
class OracleReference:
    """The true future crane-tip motion tau ahead, handed in by the simulation: the
    bound (it cannot run a winch)."""

    kind: ClassVar[str] = "oracle"
    code: ClassVar[int] = REF_PREVIEW
    needs_future: ClassVar[bool] = True
    needs_sea: ClassVar[bool] = False
    min_training: ClassVar[float] = 0.0

    def uses_kalman(self, speed: bool) -> bool:
        """Whether a Kalman filter runs on the MRU samples in this mode."""
        return False

    def fallback(self, speed: bool) -> None:
        """The simpler source used if this one cannot be trained: none (nothing to fit)."""
        return None

    def label(self, speed: bool) -> str:
        """Short name of the source as it runs in this mode (for ``fallback`` notes)."""
        return self.kind


@dataclass(frozen=True, kw_only=True)
class WienerReference:
    """The optimal linear (Wiener) forecast from the noisy MRU samples on the true
    spectrum of a synthetic sea, handed in like the oracle's preview (simulation only)."""

    kind: ClassVar[str] = "wiener"
    code: ClassVar[int] = REF_PREVIEW
    needs_future: ClassVar[bool] = True
    needs_sea: ClassVar[bool] = True
    min_training: ClassVar[float] = 0.0

    def uses_kalman(self, speed: bool) -> bool:
        """Whether a Kalman filter runs on the MRU samples in this mode."""
        return False

    def fallback(self, speed: bool) -> None:
        """The simpler source used if this one cannot be trained: none (nothing to fit)."""
        return None

    def label(self, speed: bool) -> str:
        """Short name of the source as it runs in this mode (for ``fallback`` notes)."""
        return self.kind


#: What a controller does when its predictor cannot be trained on the data it was given
#: (e.g. a Kalman modal model on a crane-tip motion that is all MRU noise, Tp 3 s): it
#: never refuses, it steps down to a simpler reference source and says so in its
#: ``fallback`` note (``"<from> -> <to>: <reason>"``; None when nothing fell back).
FALLBACK_RULE = (
    "kalman -> ar (the paper's AR, AIC order up to 40, RLS, 10 Hz block means);"
    " ar (Kalman-prefiltered) -> ar (the same AR on the raw MRU samples);"
    " ar -> measured (the MRU sample, or its filtered derivative in speed mode)."
    " The rest of the controller (Smith predictor, feedforward, gains, guards) is kept."
)

ReferenceSource = (MeasuredReference | ARReference | KalmanReference | OracleReference
                   | WienerReference)
_SOURCES = (MeasuredReference, ARReference, KalmanReference, OracleReference,
            WienerReference)
REFERENCES = tuple(c.kind for c in _SOURCES)


@dataclass(frozen=True, kw_only=True)
class GainAdaptation:
    """Online estimate of the true drive's speed gain over the model's.

    Exponentially weighted least squares of the measured hook speed on the delayed
    model's speed, over the samples where that exceeds ``gate``; the Smith
    correction, the speed limiter and the feedforward are scaled by it.

    Attributes
    ----------
    memory : float
        Memory of the estimate [s].
    prior : float
        Prior weight on ratio 1 [m^2/s^2]: 7.5 is 30 s of data at 0.05 m/s rms, so
        that small seas (weak, noise-dominated excitation) keep the model's gain.
    gate : float
        Only samples with |model speed| above this inform the estimate [m/s]
        (selecting on the regressor does not bias least squares).
    bounds : tuple of float
        The estimate is clipped to this range [-].
    """

    memory: float = 30.0
    prior: float = 7.5
    gate: float = 0.05
    bounds: tuple[float, float] = (0.5, 2.0)

    def __post_init__(self) -> None:
        require_positive("memory [s]", self.memory)
        require_positive("prior [m^2/s^2]", self.prior)
        require_positive("gate [m/s]", self.gate)
        lo, hi = self.bounds
        if not 0.0 < lo <= 1.0 <= hi:
            raise HeavecompInputError(
                f"bounds must satisfy 0 < lo <= 1 <= hi, got {self.bounds!r}")


@dataclass(frozen=True, kw_only=True)
class ControllerSpec:
    """What a controller is made of (keyword-only; see the module docstring).

    Attributes
    ----------
    name : str
        Name used on the command line and in reports.
    description : str
        One line for reports.
    tags : frozenset of str
        Which of the lists of :data:`TAGS` a preset is in (a set, tuple or list is
        taken as a frozenset); a spec of your own needs none. "live" and
        "simulation-only" are not declared: they follow from the reference
        (:meth:`has`).
    reference : ReferenceSource
        Where the reference comes from.
    smith : bool
        Close the loop through the Smith predictor (section 4.3).
    feedforward : bool
        Add the reference speed divided by the drive's speed gain to the command.
    robust : bool
        Detune the Smith-loop PID for robustness to model errors: the widest of +-40,
        30, 20, 10 % whose most robust detuning still decays at 0.1 1/s or faster
        (:func:`heavecomp.control.build.robust_tuning`).
    gain : GainAdaptation or None
        Online gain adaptation (None: the model's gain).
    ramp : float
        Fade-in/out time of the compensation [s].
    stroke_margin : float
        Distance before the stroke limit over which the guard slows the hook [m].
    """

    name: str = "custom"
    description: str = "a controller of your own"
    tags: frozenset[str] = frozenset()
    reference: ReferenceSource = field(default_factory=MeasuredReference)
    smith: bool = True
    feedforward: bool = False
    robust: bool = False
    gain: GainAdaptation | None = None
    ramp: float = 10.0
    stroke_margin: float = 0.3

    def __post_init__(self) -> None:
        if not isinstance(self.reference, _SOURCES):
            raise HeavecompInputError(
                f"reference must be one of {', '.join(c.__name__ for c in _SOURCES)},"
                f" got {self.reference!r}")
        if self.gain is not None and not isinstance(self.gain, GainAdaptation):
            raise HeavecompInputError(f"gain must be a GainAdaptation or None, got {self.gain!r}")
        require_positive("ramp [s]", self.ramp)
        require_positive("stroke_margin [m]", self.stroke_margin)
        if isinstance(self.tags, str) or not isinstance(self.tags, set | frozenset | tuple
                                                        | list):
            raise HeavecompInputError(
                f"tags must be a set of the names {', '.join(TAGS)}, got {self.tags!r}")
        for tag in self.tags:
            if tag not in TAGS:
                derived = " (it follows from the reference)" if tag in DERIVED_TAGS else ""
                raise HeavecompInputError(
                    f"tags: {tag!r} is not one of {', '.join(TAGS)}{derived}")
        object.__setattr__(self, "tags", frozenset(self.tags))  # frozen: set once, here

    def has(self, tag: str) -> bool:
        """Whether it carries ``tag``: one of its :attr:`tags`, or of :data:`DERIVED_TAGS`
        as its reference implies ("live": it needs no true future; "simulation-only": it
        does)."""
        if tag in DERIVED_TAGS:
            return (tag == "simulation-only") == self.needs_future
        return tag in self.tags

    @property
    def adapt_gain(self) -> bool:
        """Whether the gain is estimated online."""
        return self.gain is not None

    @property
    def needs_future(self) -> bool:
        """Whether it needs the true future (a simulation-only bound or comparison)."""
        return self.reference.needs_future

    def uses_kalman(self, speed: bool) -> bool:
        """Whether a Kalman filter runs on the MRU samples in this mode."""
        return self.reference.uses_kalman(speed)

    def prefilters(self, speed: bool) -> bool:
        """Whether the AR takes the Kalman-filtered motion in this mode."""
        return isinstance(self.reference, ARReference) and self.reference.prefilters(speed)

    def fallen_back(self, speed: bool, reason: str) -> tuple[ControllerSpec, str]:
        """This spec with its reference stepped down once (:data:`FALLBACK_RULE`), and the
        note ``"<from> -> <to>: <reason>"``; ``reason`` says why the source could not be
        trained. A source with nothing to train has no fallback (an error)."""
        source = self.reference
        simpler = source.fallback(speed)
        if simpler is None:
            raise RuntimeError(f"reference {source.kind!r} has no simpler fallback")
        note = f"{source.label(speed)} -> {simpler.label(speed)}: {reason}"
        return replace(self, reference=simpler), note

    def with_(self, **changes: object) -> ControllerSpec:
        """A copy with ``changes`` (e.g. ``spec.with_(ramp=5.0)``)."""
        return replace(self, **changes)


#: the earlier name of :class:`ControllerSpec`
ControllerConfig = ControllerSpec


#: the tags of the paper's four: AHC-Bench's set, reported by ``reproduce`` and ``bench``
_PAPER = frozenset({"paper", "bench"})

CONTROLLERS: dict[str, ControllerSpec] = {
    c.name: c
    for c in (
        ControllerSpec(
            name="pid", smith=False, reference=MeasuredReference(), tags=_PAPER,
            description="PID of eq. (9)-(10), no delay handling"),
        ControllerSpec(
            name="pid-smith", reference=MeasuredReference(), tags=_PAPER,
            description="PID + Smith predictor (4.3)"),
        ControllerSpec(
            name="pid-smith-ar", reference=ARReference(), tags=_PAPER | {"study"},
            description="PID + Smith + AR prediction (4.4): the paper's"),
        ControllerSpec(
            name="pid-smith-ar-ff", reference=ARReference(), feedforward=True,
            description="the paper's scheme + feedforward of the predicted speed"),
        ControllerSpec(
            name="ar-ff-robust", reference=ARReference(max_order=50), feedforward=True,
            robust=True,
            description="AR prediction (4.4, orders up to 50) + feedforward of the predicted"
            " speed + Smith-PID detuned for robustness to model errors (+-40 % in speed mode,"
            " +-30 % in displacement mode at 0.5 s)"),
        ControllerSpec(
            name="kalman", reference=KalmanReference(), feedforward=True, robust=True,
            description="Kalman prediction from all MRU samples (spectrum estimated from the"
            " training data) + feedforward + robust Smith-PID"),
        ControllerSpec(
            name="recommended", tags=frozenset({"bench", "study"}),
            reference=ARReference(max_order=100, decimation=25, prefilter="speed"),
            feedforward=True, robust=True, gain=GainAdaptation(),
            description="AR prediction (4 Hz block means, orders up to 100; in speed mode of the"
            " Kalman-filtered MRU signal) + feedforward + Smith-PID detuned for robustness to"
            " model errors + online valve-gain estimate (chosen by measurement in"
            " `heavecomp compare`)"),
        ControllerSpec(
            name="wiener", reference=WienerReference(), feedforward=True,
            description="the optimal linear (Wiener) forecast from the noisy MRU samples, which"
            " knows the true spectrum, + feedforward + Smith-PID: not realisable (the spectrum is"
            " unknown at sea), and not a bound (see information_limit); nominal Smith-PID"
            " gains, which beat the robust ones on held-out seeds 5-7"),
        ControllerSpec(
            name="oracle", reference=OracleReference(), feedforward=True, tags=_PAPER,
            description="true future crane-tip motion + feedforward, same plant and limits: the"
            " bound"),
    )
}


def names(tag: str | None = None) -> tuple[str, ...]:
    """The registered names, weakest to strongest (the order of :data:`CONTROLLERS`);
    with ``tag`` (one of :data:`TAGS` or :data:`DERIVED_TAGS`), only those that carry it."""
    if tag is None:
        return tuple(CONTROLLERS)
    require_choice("controller tag", tag, (*TAGS, *DERIVED_TAGS))
    return tuple(name for name, c in CONTROLLERS.items() if c.has(tag))


#: Controllers that can run a real winch: every one but those that need the true future.
LIVE_CONTROLLERS: tuple[str, ...] = names("live")

#: The controller a user gets without naming one: ``heavecomp simulate``'s (the rig's
#: ``[controller] name``), ``heavecomp live``'s and
#: :func:`heavecomp.live.runtime.make_controller`'s. The recommended one: it can run a
#: winch, and it stays stable under every +-30 % model error of ``compare``'s robustness
#: table, where the paper's ``pid-smith-ar`` does not.
DEFAULT_CONTROLLER = "recommended"


def controller_config(name: str | ControllerSpec) -> ControllerSpec:
    """The specification registered as ``name`` (one clear error if unknown); a
    :class:`ControllerSpec` is returned as it is (a user's own)."""
    if isinstance(name, ControllerSpec):
        return name
    require_choice("controller", name, CONTROLLERS)
    return CONTROLLERS[name]
