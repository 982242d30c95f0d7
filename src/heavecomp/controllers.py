"""The controllers heavecomp can build, by name: one registry of specifications.

A :class:`ControllerConfig` says which parts a controller uses (Smith predictor,
reference source, feedforward, robust detuning, AR settings, Kalman prefilter,
online gain estimate); :data:`CONTROLLERS` holds the named presets, weakest to
strongest. Everything that lists controllers derives from it: the CLI's choices,
the live-capable set (:data:`LIVE_CONTROLLERS`: those that need no true future),
``compare``'s columns, the rig file's check. This module imports no numerics, so
that the command line's ``--help`` stays fast.
"""

from __future__ import annotations

from dataclasses import dataclass

from heavecomp._validation import require_choice

__all__ = ["ControllerConfig", "CONTROLLERS", "LIVE_CONTROLLERS", "REFERENCES",
           "controller_config"]

REFERENCES = ("measured", "ar", "kalman", "wiener", "oracle")



@dataclass(frozen=True, kw_only=True)
class ControllerConfig:
    """Which parts a controller uses.

    Attributes
    ----------
    name : str
        Name used on the command line and in reports.
    smith : bool
        Close the loop through the Smith predictor (section 4.3).
    reference : str
        "measured", "ar" (section 4.4), "kalman" (Kalman filter on a multi-mode
        model of the spectrum estimated from the training data), "wiener" (the
        Wiener predictor on the true spectrum, handed in by the simulation like the
        oracle's preview: a prediction bound) or "oracle" (true future).
    feedforward : bool
        Add the reference speed divided by the drive's speed gain to the command.
    description : str
        One line for reports.
    robust : bool
        Detune the Smith-loop PID for robustness to model errors: the widest of +-40,
        30, 20, 10 % whose most robust detuning still decays at 0.1 1/s or faster
        (:func:`heavecomp.simulation.setup.robust_tuning`).
    ar_max_order : int
        Largest AR order AIC may choose (eq. 27) for ``reference == "ar"``.
    ar_decimation : int
        MRU samples per AR sample (block means): 10 is 10 Hz at the 100 Hz MRU rate.
    prefilter : bool or str
        Feed the AR model the Kalman-filtered crane-tip motion (all 100 Hz MRU
        samples, model fitted to the training data) instead of the raw MRU; "speed"
        or "displacement": only in that mode (see :meth:`for_mode`).
    adapt_gain : bool
        Estimate online the ratio of the true drive's speed gain to the model's
        (exponentially weighted least squares of the measured hook speed on the
        delayed model's speed over the samples where that exceeds 0.05 m/s, 30 s
        memory, clipped to [0.5, 2]) and scale the Smith correction and the
        feedforward with it.
    """

    name: str
    smith: bool
    reference: str
    feedforward: bool
    description: str
    robust: bool = False
    ar_max_order: int = 40
    ar_decimation: int = 10
    prefilter: bool | str = False
    adapt_gain: bool = False

    @property
    def uses_kalman(self) -> bool:
        """Whether a Kalman filter runs on the MRU samples."""
        return self.reference == "kalman" or self.prefilter

    def __post_init__(self) -> None:
        require_choice("reference", self.reference, REFERENCES)
        if not isinstance(self.prefilter, bool):
            require_choice("prefilter", self.prefilter, ("speed", "displacement"))

    def for_mode(self, speed: bool) -> ControllerConfig:
        """This configuration with a mode-dependent ``prefilter`` resolved to True/False."""
        if isinstance(self.prefilter, bool):
            return self
        from dataclasses import replace

        return replace(self, prefilter=self.prefilter == ("speed" if speed else "displacement"))


CONTROLLERS: dict[str, ControllerConfig] = {
    c.name: c
    for c in (
        ControllerConfig(
            name="pid", smith=False, reference="measured", feedforward=False,
            description="PID of eq. (9)-(10), no delay handling"),
        ControllerConfig(
            name="pid-smith", smith=True, reference="measured", feedforward=False,
            description="PID + Smith predictor (4.3)"),
        ControllerConfig(
            name="pid-smith-ar", smith=True, reference="ar", feedforward=False,
            description="PID + Smith + AR prediction (4.4): the paper's"
        ),
        ControllerConfig(
            name="pid-smith-ar-ff", smith=True, reference="ar", feedforward=True,
            description="the paper's scheme + feedforward of the predicted speed",
        ),
        ControllerConfig(
            name="ar-ff-robust", smith=True, reference="ar", feedforward=True,
            description="AR prediction (4.4, orders up to 50) + feedforward of the predicted"
            " speed + Smith-PID detuned for robustness to model errors (+-40 % in speed mode,"
            " +-30 % in displacement mode at 0.5 s)",
            robust=True,
            ar_max_order=50,
        ),
        ControllerConfig(
            name="kalman", smith=True, reference="kalman", feedforward=True,
            description="Kalman prediction from all MRU samples (spectrum estimated from the"
            " training data) + feedforward + robust Smith-PID",
            robust=True,
        ),
        ControllerConfig(
            name="recommended", smith=True, reference="ar", feedforward=True,
            description="AR prediction (4 Hz block means, orders up to 100; in speed mode of the"
            " Kalman-filtered MRU signal) + feedforward + Smith-PID detuned for robustness to"
            " model errors + online valve-gain estimate (chosen by measurement in"
            " `heavecomp compare`)",
            robust=True,
            ar_max_order=100,
            ar_decimation=25,
            prefilter="speed",
            adapt_gain=True,
        ),
        ControllerConfig(
            name="wiener", smith=True, reference="wiener", feedforward=True,
            description="the optimal linear (Wiener) forecast from the noisy MRU samples, which"
            " knows the true spectrum, + feedforward + Smith-PID: not realisable (the spectrum is"
            " unknown at sea), and not a bound (see information_limit); nominal Smith-PID"
            " gains, which beat the robust ones on held-out seeds 5-7",
        ),
        ControllerConfig(
            name="oracle", smith=True, reference="oracle", feedforward=True,
            description="true future crane-tip motion + feedforward, same plant and limits: the"
            " bound",
        ),
    )
}


#: Controllers that can run a real winch: every one but those that need the true future.
LIVE_CONTROLLERS: tuple[str, ...] = tuple(
    name for name, c in CONTROLLERS.items() if c.reference not in ("oracle", "wiener"))


def controller_config(name: str | ControllerConfig) -> ControllerConfig:
    """The configuration registered as ``name`` (one clear error if unknown); a
    :class:`ControllerConfig` is returned as it is (a user's own specification)."""
    if isinstance(name, ControllerConfig):
        return name
    require_choice("controller", name, CONTROLLERS)
    return CONTROLLERS[name]
