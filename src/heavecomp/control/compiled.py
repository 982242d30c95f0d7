"""The AHC controller compiled: one numba call per period, for simulation and real time.

:class:`CompiledController` is :class:`heavecomp.control.ahc.AHCController` with its
state kept in float arrays (:class:`ControllerArrays`) instead of Python objects. Its
period is :func:`heavecomp.control.period.period`, the one kernel every controller of
heavecomp runs (the readable controller in Python, the simulation engine inside its
compiled loop): this module only stores the period's bundles in arrays and calls it.

* :func:`step` -- one period at sample ``k``: the bundles loaded from the arrays
  (:func:`load_params`, :func:`load_smith`, :func:`load_state`, :func:`predictor_arrays`),
  :func:`~heavecomp.control.period.period`, the state stored back (:func:`store_state`);
* :func:`replay` -- the measurement of the samples before engaging (the differentiator,
  the MRU gate's state and counts, the AR's block in progress).

The parameters are typed NamedTuples (:class:`~heavecomp.control.law.LawParams`,
:class:`~heavecomp.control.period.MeasureParams`,
:class:`~heavecomp.control.period.SmithModel`) stored as float arrays in their field
order, and the state's array layout is that of
:class:`~heavecomp.control.period.PeriodState` (:data:`STATE_FIELDS`), read and written
whole: no slot is numbered by hand.

Training (AIC order selection, the Kalman model fit) happens once, in Python, at
:meth:`CompiledController.engage`, through the readable controller's training.

The arrays are owned by the controller; the compiled functions do no input
checking. :meth:`CompiledController.step` never returns NaN or a command outside
the drive's command limits: a non-finite MRU sample is replaced by the last good
one, and non-finite encoder readings make the controller hold its last command
(a fault after the self-check's ``stale_time``).

:meth:`CompiledController.step` calls the compiled machine code of :func:`step` for
the controller's argument types directly (:func:`machine_code`): the dispatcher's
typing of the tuple of arrays on every call cost 3 of the 7 us of a period.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from heavecomp.control.ahc import AHCController, ControllerConfig
from heavecomp.control.gate import gate_series
from heavecomp.control.kernels import fade_weight
from heavecomp.control.law import LawParams, LawState
from heavecomp.control.period import (  # noqa: F401  (re-exported)
    Inputs,
    MeasureParams,
    MeasureState,
    PeriodState,
    PredictorArrays,
    SmithModel,
    block_means,
    measurement,
    period,
)
from heavecomp.control.pid import PIDGains
from heavecomp.control.smith import SM_CVEL
from heavecomp.plant import DiscreteDrive

__all__ = [
    "ControllerArrays", "CompiledController", "MeasureParams", "MeasureState", "step",
    "replay", "STATE_FIELDS", "SMITH_FIELDS", "load_state", "store_state", "load_params",
    "load_smith", "predictor_arrays", "pack", "machine_code",
]

#: the parameter arrays' layouts: the fields of LawParams and MeasureParams (stored as
#: float arrays, one pointer to unbox per call instead of 61 floats: step() 10 -> 6 us)
_NLP = len(LawParams._fields)
_NMP = len(MeasureParams._fields)
_LAW_INDEX = {name: i for i, name in enumerate(LawParams._fields)}

#: the Smith model's array layout: SmithModel's fields, the model tuple's floats first
#: (one array instead of a tuple of 74 floats to unbox on every call)
_NSM = SM_CVEL + 1
SMITH_FIELDS = (*(f"m{i}" for i in range(_NSM)), "hold0", "hold1", "hold2", "hold3", "split")

#: the state array's layout: PeriodState's fields (MeasureState, LawState, the Smith
#: delay line's position, the Smith model copies' states)
STATE_FIELDS = (*MeasureState._fields, *LawState._fields, "pos",
                "xf0", "xf1", "xf2", "xf3", "xs0", "xs1", "xs2", "xs3")
_NM = len(MeasureState._fields)
_NL = len(LawState._fields)
_NS = len(STATE_FIELDS)
_IL = _NM + _NL  # the delay line's position, then xf and xs
_INDEX = {name: i for i, name in enumerate(STATE_FIELDS)}


def _reader(n: int):
    """A compiled, inlined ``read(a, o) -> (a[o], ..., a[o + n - 1])``: ``n`` floats of
    array ``a`` from offset ``o`` as a tuple, written out element by element.

    (numba's ``to_fixed_tuple`` builds its tuple one ``tuple_setitem`` at a time, in
    time quadratic in ``n``: loading the 74-float Smith model took 3.5 us of every
    ``step()``, the parameters 1.1 us; read element by element they take nanoseconds.)
    """
    src = ("def read(a, o):\n    return ("
           + "".join(f"a[o + {i}], " for i in range(n)) + ")\n")
    scope: dict = {}
    exec(compile(src, f"<heavecomp.control.compiled read {n}>", "exec"), scope)  # noqa: S102
    return numba.njit(inline="always")(scope["read"])


_read_law, _read_meas = _reader(_NLP), _reader(_NMP)
_read_smith, _read_hold = _reader(_NSM), _reader(4)
_read_mstate, _read_lstate = _reader(_NM), _reader(_NL)


class ControllerArrays(NamedTuple):
    """Everything :func:`step` reads and writes.

    ``law`` and ``meas`` are the parameters (:class:`~heavecomp.control.law.LawParams` and
    :class:`~heavecomp.control.period.MeasureParams` as float arrays in their field order,
    read whole by :func:`load_params`), ``smith`` the Smith model
    (:class:`~heavecomp.control.period.SmithModel`, layout :data:`SMITH_FIELDS`), ``s`` the
    scalar state (:class:`~heavecomp.control.period.PeriodState`, layout
    :data:`STATE_FIELDS`), ``line`` the Smith model's dead-time delay line, and ``ar, fc,
    kf`` the period's :class:`~heavecomp.control.period.PredictorArrays` (the AR model of
    order p, size 0 without one, and its forecasts; the steady-state Kalman filter,
    size 1, unused, without one; their row layouts there). Eight arrays: each costs
    its unboxing in every :meth:`CompiledController.step`.
    """

    law: np.ndarray
    meas: np.ndarray
    smith: np.ndarray
    s: np.ndarray
    line: np.ndarray
    ar: np.ndarray
    fc: np.ndarray
    kf: np.ndarray

    @property
    def a(self) -> np.ndarray:
        """The AR coefficients (a view; size 0: no AR) [-]."""
        return PredictorArrays(self.ar, self.fc, self.kf).a

    @property
    def kf_x(self) -> np.ndarray:
        """The Kalman filter's state (a view) [m, m/s]."""
        return PredictorArrays(self.ar, self.fc, self.kf).kf_x


@numba.njit(cache=True, inline="always")
def load_params(c):
    """The parameter arrays of ``c`` as ``(LawParams, MeasureParams)`` (of floats: a flag
    is 0.0/1.0, a count a whole number)."""
    return LawParams(*_read_law(c.law, 0)), MeasureParams(*_read_meas(c.meas, 0))


@numba.njit(cache=True, inline="always")
def load_smith(sm):
    """The Smith model array as a :class:`~heavecomp.control.period.SmithModel` of tuples
    (kept in registers by the compiled loops)."""
    return SmithModel(_read_smith(sm, 0), _read_hold(sm, _NSM), sm[_NSM + 4] != 0.0)


@numba.njit(cache=True, inline="always")
def load_state(s):
    """The state array as a :class:`~heavecomp.control.period.PeriodState` of locals.

    The compiled loops carry the state in these tuples, i.e. in registers: a state
    kept in an array element must be re-read after every store to any array (they
    may alias), which made the loop about 1.7 times slower.
    """
    return PeriodState(MeasureState(*_read_mstate(s, 0)),
                       LawState(*_read_lstate(s, _NM)), int(s[_IL]),
                       (s[_IL + 1], s[_IL + 2], s[_IL + 3], s[_IL + 4]),
                       (s[_IL + 5], s[_IL + 6], s[_IL + 7], s[_IL + 8]))


@numba.njit(cache=True, inline="always")
def store_state(s, st):
    """Write the :class:`~heavecomp.control.period.PeriodState` ``st`` into the state
    array ``s`` (:func:`load_state`'s inverse)."""
    m, c = st.meas, st.law
    for i in range(_NM):
        s[i] = m[i]
    for i in range(_NL):
        s[_NM + i] = c[i]
    s[_IL] = float(st.pos)
    s[_IL + 1], s[_IL + 2], s[_IL + 3], s[_IL + 4] = st.xf
    s[_IL + 5], s[_IL + 6], s[_IL + 7], s[_IL + 8] = st.xs


@numba.njit(cache=True, inline="always")
def predictor_arrays(c):
    """The period's :class:`~heavecomp.control.period.PredictorArrays` of ``c``."""
    return PredictorArrays(c.ar, c.fc, c.kf)


@numba.njit(cache=True, error_model="numpy")
def step(c, k, zk, y, v, op_y, op_v, pz, pv):
    """One period at sample ``k``: the spool command [-] (also the state's last_u).

    ``zk`` is the MRU sample [m]; ``y, v`` the winch displacement [m] and speed [m/s];
    ``op_y, op_v`` the operator's hoisting travel [m] and speed [m/s]; ``pz, pv`` the
    preview (z, dz/dt) at t + tau for the oracle/wiener references [m, m/s] (ignored
    otherwise).
    """
    lp, mp = load_params(c)
    u, st = period(lp, mp, load_smith(c.smith), load_state(c.s), c.line, predictor_arrays(c),
                   Inputs(k, zk, y, v, op_y, op_v, pz, pv), True)
    store_state(c.s, st)
    return u


@numba.njit(cache=True)
def replay(c, z):
    """The measurement of samples ``z`` at k = 0, 1, ... (the data before engaging)."""
    _, mp = load_params(c)
    pa = predictor_arrays(c)
    st = load_state(c.s)
    m = st.meas
    for k in range(z.shape[0]):
        _, _, m = measurement(mp, m, pa, k, z[k])
    store_state(c.s, PeriodState(m, st.law, st.pos, st.xf, st.xs))


def machine_code(dispatcher, *args):
    """The compiled entry point of numba ``dispatcher`` for the types of ``args``.

    Called with arguments of those types, it runs the machine code without the
    dispatcher's typing of the arguments on every call (for :func:`step`'s tuple of
    arrays: 3 us of a 7 us period). The compiled code is loaded from numba's cache
    (or compiled) here, once.
    """
    sig = tuple(numba.typeof(a) for a in args)
    dispatcher.compile(sig)
    return dispatcher.overloads[sig].entry_point


def pack(ctrl: AHCController, k_on: int, k_blk0: int) -> ControllerArrays:
    """Flatten an engaged :class:`AHCController` (trained predictors) into arrays.

    Parameters
    ----------
    ctrl : AHCController
        Engaged: its period's bundles (:attr:`AHCController.period_state` ...) are
        stored, the arrays copied.
    k_on : int
        Sample index of engagement [-].
    k_blk0 : int
        First sample index the compiled AR acquisition takes [-] (the samples from
        there to the engagement are replayed, :func:`replay`).
    """
    mp = ctrl.measure_params._replace(k_on=int(k_on), k_blk0=int(k_blk0))
    sm, st = ctrl.smith_model, ctrl.period_state
    state = np.array([*st.meas, *st.law, float(st.pos), *st.xf, *st.xs], dtype=float)
    smith = np.array([*sm.m, *sm.hold, float(sm.split)], dtype=float)
    return ControllerArrays(
        np.array([float(v) for v in ctrl.params]), np.array([float(v) for v in mp]), smith,
        state, ctrl.line.copy(),
        *(np.array(a, dtype=float, order="C") for a in ctrl.predictor_arrays))


class CompiledController:
    """The AHC controller with a compiled ``step()`` for a real winch (fixed period).

    Same parameters as :class:`heavecomp.control.ahc.AHCController` (keywords such
    as ``ramp``, ``ar``, ``modal`` are passed on), which it uses
    to train its predictors at :meth:`engage`. The controller is a fixed-rate
    sampler: call :meth:`observe` (before engaging) or :meth:`step` once per
    period ``model.dt``; sample k is taken as time k * dt.

    Examples
    --------
    >>> from heavecomp.scenarios import AHC_BENCH, bench_scenario
    >>> from heavecomp.simulation import prepare
    >>> sc = bench_scenario(AHC_BENCH.cases[3], "displacement", 0)
    >>> setup = prepare(sc, "recommended")
    >>> ctrl = setup.new_compiled_controller()
    >>> for z in setup.motion.z_meas[:setup.k_on]:
    ...     ctrl.observe(z)
    >>> ctrl.engage()
    >>> u = ctrl.step(sc.t_on, setup.motion.z_meas[setup.k_on], 0.0, 0.0)
    >>> ctrl.u_min <= u <= ctrl.u_max
    True
    """

    def __init__(
        self,
        config: ControllerConfig,
        model: DiscreteDrive,
        gains: PIDGains,
        speed: bool,
        *,
        simulation: bool = False,
        **kwargs,
    ) -> None:
        if config.needs_future and not simulation:
            from heavecomp._validation import HeavecompInputError

            raise HeavecompInputError(
                f"controller {config.name!r} needs the true future (a simulation bound);"
                " it cannot run a winch: choose e.g. 'recommended'"
            )
        self._py = AHCController(config, model, gains, speed, **kwargs)
        self.config = self._py.config
        self.model = model
        self.dt = model.dt
        self.u_hold = self._py.u_hold
        self.u_min, self.u_max = self._py.u_min, self._py.u_max
        self._samples: list[float] = []  # the training samples of observe() ...
        self._blocks: list[np.ndarray] = []  # ... and of observe_many(), in order
        self.arrays: ControllerArrays | None = None
        self._step = step  # the compiled period (its machine code from the first step)
        self.k = 0
        self.engaged = False

    @classmethod
    def from_controller(cls, ctrl: AHCController, simulation: bool = False) -> CompiledController:
        """A compiled twin of a fresh (not yet engaged) :class:`AHCController`.

        ``simulation=True`` admits the references that need the true future
        (``needs_future``: the oracle's and the Wiener forecast's), which the simulation
        engine hands in as a preview.
        """
        return cls(ctrl.config, ctrl.model, ctrl.gains, ctrl.speed, simulation=simulation,
                   ramp=ctrl.ramp, stroke_margin=ctrl.stroke_margin, ar=ctrl.ar,
                   modal=ctrl.modal, speed_margin=ctrl.speed_margin,
                   position_time=ctrl.position_time, mru_latency=ctrl.mru_latency,
                   mru_max_heave=ctrl.mru_max_heave, mru_max_jump=ctrl.mru_max_jump,
                   recovery=ctrl.recovery)

    @property
    def last_u(self) -> float:
        """The last command sent (the holding spool before engaging) [-]."""
        return self.u_hold if self.arrays is None else self._state("last_u")

    @property
    def limited(self) -> bool:
        """Whether the last command was clipped by the speed limit or the stroke guard."""
        return self.arrays is not None and bool(self._state("limited"))

    @property
    def limit_flags(self) -> int:
        """SPEED_LIMIT (8) | STROKE_GUARD (16) bits of the last command."""
        return 0 if self.arrays is None else int(self._state("limited")) << 3

    @property
    def gain_ratio(self) -> float:
        """Online estimate of true / model drive gain (1 without adaptation) [-]."""
        return 1.0 if self.arrays is None else self._state("ratio")

    @property
    def implausible(self) -> int:
        """MRU samples refused by the plausibility gate so far (engaged or training) [-]."""
        return self._py.implausible if self.arrays is None else int(self._state("implausible"))

    @property
    def lost(self) -> int:
        """MRU samples lost (not finite) so far [-]."""
        return self._py.lost if self.arrays is None else int(self._state("lost"))

    @property
    def fallback(self) -> str | None:
        """``"<from> -> <to>: <reason>"`` if a predictor could not be trained at
        :meth:`engage` and a simpler reference runs instead (None otherwise)."""
        return self._py.fallback

    @property
    def fault(self) -> int:
        """The fault being handled (:mod:`heavecomp.control.health` code, 0: none): while
        it is not 0 the controller runs its fail-safe, not compensation."""
        return 0 if self.arrays is None else int(self._state("fault"))

    @property
    def faults(self) -> int:
        """Faults declared so far [-]."""
        return 0 if self.arrays is None else int(self._state("faults"))

    def inject_fault(self) -> None:
        """Corrupt the controller's state (its PID integral becomes NaN), so that the
        next period's self-check declares a state fault: for drills and tests."""
        if self.arrays is None:
            raise RuntimeError("inject_fault() needs an engaged controller")
        self.arrays.s[_INDEX["integral"]] = math.nan

    def _state(self, name: str) -> float:
        """A field of the state array (:data:`STATE_FIELDS`)."""
        return float(self.arrays.s[_INDEX[name]])

    @property
    def observed(self) -> np.ndarray:
        """The MRU samples observed before engaging (the training window) [m]."""
        self._flush()
        return np.concatenate(self._blocks) if self._blocks else np.zeros(0)

    def _flush(self) -> None:
        """The samples of observe() as a block (after the earlier blocks)."""
        if self._samples:
            self._blocks.append(np.array(self._samples, dtype=float))
            self._samples = []

    def observe(self, z_meas: float) -> None:
        """Take one MRU sample [m] while compensation is off (training data)."""
        if self.engaged:
            raise RuntimeError("observe() is for the samples before engage(); use step()")
        self._samples.append(float(z_meas))
        self.k += 1

    def observe_many(self, z_meas: np.ndarray) -> None:
        """:meth:`observe` for each sample of ``z_meas`` [m]."""
        if self.engaged:
            raise RuntimeError("observe() is for the samples before engage(); use step()")
        self._flush()
        self._blocks.append(np.array(z_meas, dtype=float).reshape(-1))
        self.k += len(z_meas)

    def engage(self, t: float | None = None, u_now: float | None = None) -> None:
        """Train on the observed samples and switch compensation on (bumpless).

        Parameters
        ----------
        t : float or None
            Time of engagement [s] (default: the current sample, k dt).
        u_now : float or None
            Spool command the valve holds now [-] (default: the model's holding spool).
        """
        if self.engaged:
            return
        py = self._py
        k_on = self.k
        t_on = k_on * self.dt if t is None else float(t)
        u_now = self.u_hold if u_now is None else float(u_now)
        raw = self.observed
        # the samples as the plausibility gate takes them (lost and implausible ones held,
        # 0 before the first good one), as measure() and AHCController do
        z = gate_series(raw, py.gate_params)[0]
        k_blk0 = k_on
        if py.uses_kalman:
            py.preload(z)
            py.engage(t_on, u_now)  # fits the Kalman model, warms it up, trains the AR
        elif py.ar is not None:
            d = py.ar.decimation
            k_blk0 = (k_on // d) * d
            if py.ar.block_mean:  # the AR data acquisition before engaging, compiled
                py.ar.add_training(block_means(z[:k_blk0], d),
                                   (k_blk0 - 1 - 0.5 * (d - 1)) * self.dt)
            else:
                for k in range(k_blk0):
                    py.ar.collect(k, float(z[k]))
            py.engage(t_on, u_now)  # trains the AR (or falls back, AHCController.engage)
        else:
            py.engage(t_on, u_now)
        self.arrays = pack(py, k_on, k_blk0)
        if raw.size:  # differentiator, gate state and counts (and the AR's partial block)
            replay(self.arrays, raw)
        self._step = self._first_step
        self._samples, self._blocks = [], []
        self.engaged = True

    def _first_step(self, *args) -> float:
        """The first period: :func:`step` through its machine code (:func:`machine_code`,
        for the arguments' types of :meth:`step`), which the later periods call."""
        self._step = machine_code(step, self.arrays, self.k, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        return self._step(*args)

    def disengage(self, t: float | None = None) -> None:
        """Start fading compensation out now (the winch follows the fade to rest)."""
        if self.arrays is not None:
            self.schedule_off(self.k)

    def schedule_off(self, k_off: int) -> None:
        """Fade compensation out from sample ``k_off`` on (now or later; after engage)."""
        lp = LawParams(*self.arrays.law.tolist())
        t_off = k_off * self.dt
        w_off = fade_weight(t_off, lp.t_on, lp.w_on, lp.t_off, lp.w_off, lp.ramp)
        self.arrays.law[_LAW_INDEX["t_off"]] = t_off
        self.arrays.law[_LAW_INDEX["w_off"]] = w_off

    def step(
        self,
        t: float,
        z_meas: float,
        y: float,
        v: float,
        operator_y: float = 0.0,
        operator_v: float = 0.0,
        preview: tuple[float, float] | None = None,
    ) -> float:
        """One controller period while compensating: the spool command [-].

        Parameters
        ----------
        t : float
            Caller's time [s]; informative only (the controller counts periods).
        z_meas : float
            MRU crane-tip vertical displacement [m] (NaN: lost sample, the last one is held).
        y, v : float
            Winch compensation displacement [m] and speed [m/s] (NaN: no encoder,
            the holding spool is sent).
        operator_y, operator_v : float
            Operator's commanded hook travel [m] and speed [m/s].
        preview : tuple of float or None
            True (z, dz/dt) at t + tau, for the references that need the true future
            (simulation only) [m, m/s].
        """
        if not self.engaged:
            self.engage()
        pz, pv = (0.0, 0.0) if preview is None else preview
        try:
            u = self._step(self.arrays, self.k, z_meas, y, v, operator_y, operator_v, pz, pv)
        except TypeError:  # an argument of another type: the dispatcher types it (or says why)
            u = step(self.arrays, self.k, z_meas, y, v, operator_y, operator_v, pz, pv)
        self.k += 1
        return u
