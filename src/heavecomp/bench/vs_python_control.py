"""The ``pid-smith`` closed loop in heavecomp and in python-control, side by side.

In a run where no nonlinearity acts (no command clip, stroke guard, relief valve
or end stop), the loop of :mod:`heavecomp.simulation.reference` is linear, and from
engagement on time-invariant apart from the reference fade-in. With ``T_s`` the
controller period and ``tau = (m + f) T_s`` the dead time:

* drive, exact zero-order hold split at ``f T_s`` (:class:`heavecomp.plant.DiscreteDrive`)::

      x[k+1] = Phi_b (Phi_a x[k] + Gam_a [u[k-m-1], d[k]]) + Gam_b [u[k-m], d[k]]

  loaded by ``d[k] = g + (a_P[k] + a_P[k+1]) / 2`` (rope tension, averaged over the
  step as in the loop);
* dead time: a shift register of the ``m + 1`` last commands;
* Smith predictor, eq. (11)-(14) (:class:`heavecomp.control.smith.SmithPredictor`):
  an undelayed model copy ``x_f`` and a copy ``x_s`` behind its own register, both
  loaded by ``g``; feedback ``f = v + c_v (x_f - x_s)`` (speed mode, section 5.1) or
  ``f = y + c_y (x_f - x_s)`` (displacement mode, 5.2);
* PID, eq. (9)-(10) (:class:`heavecomp.control.pid.PID`): ``e = r - f``,
  ``I[k+1] = I[k] + K_P T_s / T_I e[k]``, ``u[k] = K_P (e[k] + D[k]) + I[k+1]``, the
  derivative ``D`` filtered by ``T_D / N`` (backward Euler), 0 on the first sample;
* reference ``r = w(t) s(t)``: ``s`` the MRU sample (displacement) or its filtered
  derivative (speed, :class:`heavecomp.control.reference.FilteredDifferentiator`),
  ``w`` the smoothstep fade-in of :meth:`heavecomp.control.ahc.AHCController.fade`;
* before ``t_on`` the winch is braked at its holding equilibrium, the command is the
  holding spool and the PID and the Smith copies wait (bumpless engagement).

The python-control side builds exactly this from python-control systems (``ss``
blocks with the drive's ZOH matrices, the dead time as a discrete shift-register
``ss``, a ``summing_junction``, the PID as a discrete ``ss``, closed by
``interconnect``) and simulates it two ways, both timed:

* ``forced_response``: the closed loop is one discrete LTI ``StateSpace``, run from
  ``t_on`` with the state at engagement; the differentiator is a discrete ``tf`` run
  by ``forced_response`` from ``t = 0``, and the fade ``w s`` is an input prepared
  with numpy (what a python-control user writes for an LTI loop);
* ``input_output_response``: the whole run in one call: the same LTI loop behind a
  static ``nlsys`` block for the fade (``r = w(t) s``, the only time-varying part)
  and the differentiator, interconnected; before ``t_on`` the drive's load input is
  held at ``g``, so that the loop sits at its holding equilibrium (the brake).

The interconnection's matrices are handed over as a plain ``StateSpace``: inside
``input_output_response`` a ``LinearICSystem`` steps its seven subsystems one by one
and takes about 7 times longer. The outputs are compared sample by sample with the
compiled engine's (:func:`heavecomp.simulation.kernel.run_fast`); they agree to
~1e-13 m, rounding (different association of the same products).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from heavecomp import __version__
from heavecomp._validation import HeavecompInputError, require_range
from heavecomp.bench._timing import median_time, require_repeats
from heavecomp.hydraulics import GRAVITY
from heavecomp.plant import RELIEF, DiscreteDrive
from heavecomp.scenarios import AHC_BENCH, Scenario, bench_scenario
from heavecomp.simulation import RunSetup, Traces, prepare

__all__ = [
    "CONTROLLER",
    "loop_scenario",
    "ControlLoopResponse",
    "closed_loop_system",
    "python_control_forced",
    "python_control_io",
    "linearity_report",
    "compare_python_control",
]

CONTROLLER = "pid-smith"
_CASE = AHC_BENCH.cases[3]  # S4: Hs 2 m, Tp 8 s
_MODE = "speed"  # Table 1's system; displacement mode saturates (raw MRU noise, kp 11)
_INSTALL = "install the bench extra: pip install 'heavecomp[bench]'"


def _control() -> ModuleType:
    """python-control, imported lazily (it belongs to the ``bench`` extra)."""
    try:
        import control
    except ImportError:  # pragma: no cover - depends on the environment
        raise HeavecompInputError(
            f"the python-control comparison needs python-control; {_INSTALL}"
        ) from None
    return control


def loop_scenario(seconds: float = 700.0, seed: int = 0) -> Scenario:
    """The compared run: AHC-Bench S4 (Hs 2 m, Tp 8 s), speed mode, ``seconds`` long.

    In this run no nonlinearity of the loop acts (checked by
    :func:`compare_python_control`). For ``seconds`` < 700 the AHC-Bench timeline
    (compensation on at 100 s, metrics from 120 s) is scaled by ``seconds / 700``
    and rounded to whole seconds.

    Parameters
    ----------
    seconds : float
        Run length t_end [s], 20 .. 7200.
    seed : int
        Seed of the sea and the MRU noise.

    Returns
    -------
    Scenario
    """
    t_end = require_range("seconds [s]", seconds, 20.0, 7200.0)
    scale = min(t_end / AHC_BENCH.t_end, 1.0)
    return bench_scenario(  # whole seconds: engagement on a sample; the linear drive
        _CASE, _MODE, seed, t_end=t_end, t_on=float(round(AHC_BENCH.t_on * scale)),
        t_metric=float(round(AHC_BENCH.t_metric * scale)), plant_kind="linear",
    )


@dataclass(frozen=True)
class ControlLoopResponse:
    """Full-rate outputs of the python-control simulation of the loop (SI units).

    Attributes
    ----------
    y, v : np.ndarray
        Winch compensation displacement [m] and speed [m/s].
    u : np.ndarray
        Spool command [-].
    p : np.ndarray
        Load pressure [Pa].
    y_pred : np.ndarray
        Stroke-guard prediction y + c_y (x_f - x_s) [m].
    n_states : int
        States of the simulated python-control system [-].
    """

    y: np.ndarray
    v: np.ndarray
    u: np.ndarray
    p: np.ndarray
    y_pred: np.ndarray
    n_states: int


# --------------------------------------------------------------------------- blocks


def _smoothstep(s: np.ndarray) -> np.ndarray:
    """0 .. 1 with zero slope at both ends, as :func:`heavecomp.control.ahc.smoothstep`."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def _drive_block(ct: ModuleType, drive: DiscreteDrive, inputs: list[str],
                 outputs: list[str], name: str) -> Any:
    """The drive over one period as an ``ss``: inputs (u[k-m-1], u[k-m], load), 3 outputs.

    x+ = Phi_b Phi_a x + Phi_b Gam_a [u1, d] + Gam_b [u2, d] (the split step of
    :meth:`heavecomp.plant.DiscreteDrive.step`); outputs y = c_y x, v = c_v x, p_L.
    """
    a = drive.phi_b @ drive.phi_a
    b = np.column_stack([
        drive.phi_b @ drive.gam_a[:, 0],
        drive.gam_b[:, 0],
        drive.phi_b @ drive.gam_a[:, 1] + drive.gam_b[:, 1],
    ])
    c = np.vstack([drive.c_pos, drive.c_vel, [0.0, 1.0, 0.0, 0.0]])
    return ct.ss(a, b, c, np.zeros((3, 3)), drive.dt, inputs=inputs, outputs=outputs,
                 name=name)


def _undelayed_block(ct: ModuleType, drive: DiscreteDrive, outputs: list[str],
                     name: str) -> Any:
    """The Smith predictor's undelayed model copy G: inputs (u, g), outputs (y_f, v_f)."""
    a = drive.phi_b @ drive.phi_a
    b = drive.phi_b @ drive.gam_a + drive.gam_b
    c = np.vstack([drive.c_pos, drive.c_vel])
    return ct.ss(a, b, c, np.zeros((2, 2)), drive.dt, inputs=["u", "g0"], outputs=outputs,
                 name=name)


def _register_block(ct: ModuleType, drive: DiscreteDrive, outputs: list[str],
                    name: str) -> Any:
    """The dead time tau = (m + f) T_s as a shift register of the m + 1 last commands.

    State s_j = u[k-j], j = 1 .. m+1; outputs (u[k-m-1], u[k-m]), the commands the
    actuator sees over the first f T_s and the rest of the period (:mod:`heavecomp.delay`).
    """
    m = drive.dead_time.whole
    n = m + 1
    a = np.eye(n, k=-1)
    b = np.zeros((n, 1))
    b[0, 0] = 1.0
    c = np.zeros((2, n))
    d = np.zeros((2, 1))
    c[0, m] = 1.0
    if m >= 1:
        c[1, m - 1] = 1.0
    else:  # tau < T_s: the second part of the period already sees u[k]
        d[1, 0] = 1.0
    return ct.ss(a, b, c, d, drive.dt, inputs=["u"], outputs=outputs, name=name)


def _pid_block(ct: ModuleType, setup: RunSetup) -> tuple[Any, np.ndarray]:
    """The PID of eq. (9)-(10) as a discrete ``ss`` from ``e`` to ``u``, and its state at t_on.

    States: the integral I in command units (preset to the holding spool: bumpless),
    and with T_D > 0 the filtered derivative D[k-1] and the error e[k-1]:
    D[k] = a D[k-1] + b (e[k] - e[k-1]), a = (T_D/N) / (T_D/N + T_s), b = T_D / (T_D/N + T_s).
    At engagement e = 0 (r = w(t_on) s = 0, y = v = 0 and x_f = x_s), so the starting
    e[k-1] = 0 gives the loop's first derivative, 0.
    """
    g, dt = setup.gains, setup.scenario.system.dt
    ki = g.kp * dt / g.ti if math.isfinite(g.ti) else 0.0
    u0 = setup.drive.winch.hold_spool
    if g.td > 0.0:
        tf = g.td / g.n_filter
        a_d, b_d = tf / (tf + dt), g.td / (tf + dt)
        a = np.array([[1.0, 0.0, 0.0], [0.0, a_d, -b_d], [0.0, 0.0, 0.0]])
        b = np.array([[ki], [b_d], [1.0]])
        c = np.array([[1.0, g.kp * a_d, -g.kp * b_d]])
        d = np.array([[g.kp + ki + g.kp * b_d]])
        x0 = np.array([u0, 0.0, 0.0])
    else:
        a, b, c, d = np.eye(1), np.array([[ki]]), np.eye(1), np.array([[g.kp + ki]])
        x0 = np.array([u0])
    return ct.ss(a, b, c, d, dt, inputs=["e"], outputs=["u"], name="pid"), x0


def _position_block(ct: ModuleType, setup: RunSetup) -> Any:
    """Speed mode's position hold (:func:`heavecomp.control.kernels.position_hold`) as an ``ss``.

    lp[k] = (1 - a) lp[k-1] + a (z[k] - y[k]), v_pos[k] = lp[k] / T; state lp[k-1].
    """
    ctrl = setup.new_controller()
    a, tc = ctrl._alpha_pos, ctrl.position_time
    return ct.ss([[1.0 - a]], [[a, -a]], [[(1.0 - a) / tc]], [[a / tc, -a / tc]],
                 setup.scenario.system.dt, inputs=["z", "y"], outputs=["vpos"], name="position")


def _loop_blocks(ct: ModuleType, setup: RunSetup) -> tuple[list[Any], list[np.ndarray]]:
    """Drive, dead time, Smith model copies, feedback junction and PID, with states at t_on.

    States at engagement: drive at its holding state, registers full of the holding
    spool, both model copies at the model's holding state, the PID preset.
    """
    drive, model, speed = setup.drive, setup.model, setup.scenario.speed_mode
    hold = drive.winch.hold_spool
    plant = _drive_block(ct, drive, ["u1", "u2", "d"], ["y", "v", "p"], "plant")
    line = _register_block(ct, drive, ["u1", "u2"], "dead_time")
    fast = _undelayed_block(ct, model, ["yf", "vf"], "model")
    mline = _register_block(ct, model, ["um1", "um2"], "model_dead_time")
    slow = _drive_block(ct, model, ["um1", "um2", "g0"], ["ys", "vs", "ps"], "model_delayed")
    # f = output + (G u - G e^{-tau s} u), e = r - f  (eq. 11-14)
    fb = ["-v", "-vf", "vs"] if speed else ["-y", "-yf", "ys"]
    # speed mode: r + v_pos, the slow position hold on the measured residual z - y
    junction = ct.summing_junction(["r", "vpos", *fb] if speed else ["r", *fb], "e",
                                   name="feedback")
    pid, x_pid = _pid_block(ct, setup)
    blocks = [plant, line, fast, mline, slow, junction, pid]
    x0 = [drive.x_hold, np.full(line.nstates, hold), model.x_hold,
          np.full(mline.nstates, hold), model.x_hold, np.zeros(0), x_pid]
    if speed:
        blocks.append(_position_block(ct, setup))
        x0.append(np.zeros(1))
    return blocks, x0


_OUTPUTS = ["y", "v", "p", "u", "yf", "ys"]


def closed_loop_system(setup: RunSetup, z_name: str = "z") -> tuple[Any, np.ndarray]:
    """The engaged ``pid-smith`` loop as one python-control LTI system, and its state at t_on.

    Parameters
    ----------
    setup : RunSetup
        A prepared ``pid-smith`` run (:func:`heavecomp.simulation.prepare`).

    Returns
    -------
    system : control.StateSpace
        Discrete-time (dt = T_s), inputs (r, d, g0, z): the reference [m/s or m], the
        drive's load g + a_P and the model copies' load g [m/s^2], the MRU sample
        (speed mode's position hold) [m]; outputs
        (y, v, p, u, yf, ys) [m, m/s, Pa, -, m, m].
    x0 : np.ndarray
        State at engagement (see :func:`_loop_blocks`), in the order of ``system``'s states.
    z_name : str
        Name of the MRU input.
    """
    ct = _control()
    blocks, x0 = _loop_blocks(ct, setup)
    loop = ct.interconnect(blocks, inplist=["r", "d", "g0", "z"], outlist=_OUTPUTS,
                           check_unused=False)
    inputs = ["r", "d", "g0", z_name]
    # a plain StateSpace of the interconnection's matrices: a LinearICSystem would step
    # its subsystems one by one inside input_output_response
    system = ct.ss(loop.A, loop.B, loop.C, loop.D, loop.dt, inputs=inputs,
                   outputs=_OUTPUTS, states=loop.state_labels, name="pid_smith_loop")
    return system, np.concatenate(x0)


def _whole_run_system(ct: ModuleType, setup: RunSetup) -> tuple[Any, np.ndarray]:
    """Reference source, fade-in and the loop in one ``interconnect``, and the state at t = 0.

    The fade is a static ``nlsys`` block, ``r = w(t) s``; the source ``s`` is the
    differentiator (speed mode, at rest at t = 0 as the loop's biquad) or the MRU
    sample itself; the loop is :func:`closed_loop_system`, starting at its holding
    state (see :func:`python_control_io` for the time before ``t_on``).
    """
    sc = setup.scenario
    ramp = setup.new_controller().ramp
    t_on = sc.t_on

    def fade(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
        s = min(max((t - t_on) / ramp, 0.0), 1.0)  # AHCController.fade, smoothstep
        return s * s * (3.0 - 2.0 * s) * u

    def engaged(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
        return u[:1] if t >= t_on else u[1:]  # before t_on z - y = 0: the hold waits

    gate = ct.nlsys(None, fade, inputs=["s"], outputs=["r"], dt=sc.system.dt, name="fade")
    hold_gate = ct.nlsys(None, engaged, inputs=["z", "y"], outputs=["zg"], dt=sc.system.dt,
                         name="engaged")
    loop, x_loop = closed_loop_system(setup, z_name="zg")
    if sc.speed_mode:
        src = ct.ss(_differentiator(ct, setup), inputs=["z"], outputs=["s"], name="diff")
    else:
        src = ct.ss([], [], [], [[1.0]], sc.system.dt, inputs=["z"], outputs=["s"], name="mru")
    system = ct.interconnect([src, gate, hold_gate, loop], inplist=["z", "d", "g0"],
                             outlist=_OUTPUTS, check_unused=False, name="pid_smith_run")
    return system, np.concatenate([np.zeros(src.nstates), x_loop])


def _inputs(setup: RunSetup) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample times [s], the fade weight w [-] and the drive load d = g + mean a_P [m/s^2]."""
    sc, m = setup.scenario, setup.motion
    t = np.arange(setup.n) * sc.system.dt
    ramp = setup.new_controller().ramp
    w = _smoothstep((t - sc.t_on) / ramp)
    d = np.empty(setup.n)
    d[:-1] = GRAVITY + 0.5 * (m.az[:-1] + m.az[1:])  # averaged over each step, as the loop
    d[-1] = GRAVITY + m.az[-1]  # (not used: the last state is not stepped)
    return t, w, d


def _differentiator(ct: ModuleType, setup: RunSetup) -> Any:
    """The speed reference's filtered differentiator as a discrete ``tf`` (Tustin biquad)."""
    diff = setup.new_controller().differentiator
    return ct.tf(diff.b, diff.a, setup.scenario.system.dt)


def python_control_forced(setup: RunSetup) -> ControlLoopResponse:
    """Simulate the loop with python-control's ``forced_response`` (LTI closed loop).

    Parameters
    ----------
    setup : RunSetup
        A prepared ``pid-smith`` run.

    Returns
    -------
    ControlLoopResponse
    """
    ct = _control()
    sc, m, drive = setup.scenario, setup.motion, setup.drive
    t, w, d = _inputs(setup)
    if sc.speed_mode:
        src = ct.forced_response(_differentiator(ct, setup), t, np.asarray(m.z_meas)).outputs
    else:
        src = np.asarray(m.z_meas)
    r = w * src
    system, x0 = closed_loop_system(setup)
    k = setup.k_on
    u_in = np.vstack([r[k:], d[k:], np.full(setup.n - k, GRAVITY), np.asarray(m.z_meas)[k:]])
    out = ct.forced_response(system, t[k:], u_in, X0=x0).outputs
    n = setup.n
    y, v, p, u, y_pred = (np.empty(n) for _ in range(5))
    y[:k] = drive.c_pos @ drive.x_hold  # braked before t_on
    v[:k] = drive.c_vel @ drive.x_hold
    p[:k] = drive.x_hold[1]
    u[:k] = drive.winch.hold_spool
    y_pred[:k] = y[:k]
    y[k:], v[k:], p[k:], u[k:] = out[0], out[1], out[2], out[3]
    y_pred[k:] = out[0] + out[4] - out[5]
    return ControlLoopResponse(y, v, u, p, y_pred, system.nstates)


def python_control_io(setup: RunSetup) -> ControlLoopResponse:
    """Simulate the whole run with python-control's ``input_output_response`` in one call.

    The system of :func:`_whole_run_system`: the LTI loop of :func:`closed_loop_system`
    behind the fade block and the reference source, from t = 0. Before ``t_on`` the
    reference is 0 and the drive's load input is held at ``g``: the loop then sits at
    its holding equilibrium (holding spool in both registers, drive and model copies at
    their holding states, e = 0), which is the brake; it stays there up to rounding
    (the drift of theta over 100 s is ~1e-12 rad, 1e-14 m of hook travel).

    Parameters
    ----------
    setup : RunSetup
        A prepared ``pid-smith`` run.

    Returns
    -------
    ControlLoopResponse
    """
    ct = _control()
    t, _, d = _inputs(setup)
    system, x0 = _whole_run_system(ct, setup)
    d_in = np.where(np.arange(setup.n) < setup.k_on, GRAVITY, d)  # braked: load g only
    z = np.asarray(setup.motion.z_meas)
    out = ct.input_output_response(system, t, [z, d_in, np.full(setup.n, GRAVITY)], x0).outputs
    return ControlLoopResponse(out[0], out[1], out[3], out[2], out[0] + out[4] - out[5],
                               system.nstates)


# --------------------------------------------------------------------------- checks


def linearity_report(
    setup: RunSetup, traces: Traces, y_pred: np.ndarray | None = None
) -> dict[str, float]:
    """Check that no nonlinearity of the loop acted in ``traces``; raise if one did.

    The loop is linear only while no limit acts (``traces.flags`` all 0: no speed
    clip or anti-windup freeze, no stroke guard, spool saturation, relief valve or
    end stop), the load pressure stays below the supply pressure (the linear plant
    is the paper's eq. (1), an orifice valve could not deliver above it) and the hook
    stays clear of the end stop. The guard acts where the predicted
    stroke ``y_pred`` comes within ``stroke_margin`` of the limit, so that is checked
    too when ``y_pred`` (from the python-control run) is given.

    Parameters
    ----------
    setup : RunSetup
        The run.
    traces : Traces
        heavecomp's traces of it.
    y_pred : np.ndarray or None
        The stroke guard's prediction y + c_y (x_f - x_s) at every sample [m].

    Returns
    -------
    dict
        ``limited_samples`` [-], ``max_abs_pressure_over_supply`` [-],
        ``max_abs_stroke_m``, ``max_abs_stroke_prediction_m`` (NaN if not given) and
        ``stroke_guard_from_m``, where the guard starts to act [m].

    Raises
    ------
    HeavecompInputError
        If a limit acted, naming which.
    """
    w = setup.drive.winch
    ctrl = setup.new_controller()
    guard_from = ctrl.stroke - ctrl.stroke_margin
    report = {
        "limited_samples": int(np.count_nonzero(traces.flags & np.uint8(0xFF ^ RELIEF))),
        "relief_samples": int(np.count_nonzero(traces.flags & RELIEF)),
        "max_abs_pressure_over_supply": float(np.max(traces.p_peak) / w.supply_pressure),
        "max_abs_stroke_m": float(np.max(np.abs(traces.y))),
        "max_abs_stroke_prediction_m": math.nan if y_pred is None
        else float(np.max(np.abs(y_pred))),
        "stroke_guard_from_m": guard_from,
    }
    problems = []
    if report["limited_samples"]:
        problems.append(f"the command was clipped at {report['limited_samples']} samples")
    if report["relief_samples"] or report["max_abs_pressure_over_supply"] >= 1.0:
        problems.append("the relief valves capped the load pressure")
    if report["max_abs_stroke_m"] >= guard_from:
        problems.append(f"the hook came within {ctrl.stroke_margin:g} m of the stroke limit")
    if y_pred is not None and report["max_abs_stroke_prediction_m"] >= guard_from:
        problems.append("the stroke guard's prediction entered its band")
    if problems:
        raise HeavecompInputError(
            "the python-control comparison needs a run in which no nonlinearity acts, but "
            + "; ".join(problems) + f" ({_describe(setup.scenario)})"
        )
    return report


def _describe(sc: Scenario) -> str:
    return (
        f"Hs {sc.sea.hs:g} m, Tp {sc.sea.tp:g} s, {sc.mode} mode, seed {sc.seed},"
        f" {sc.t_end:g} s at {1.0 / sc.system.dt:g} Hz, tau {sc.system.delay:g} s, on at"
        f" {sc.t_on:g} s"
    )


def _require_supported(sc: Scenario) -> None:
    """The python-control model covers no operator travel and no switch-off."""
    if sc.operator_speed != 0.0:
        raise HeavecompInputError(
            f"the python-control comparison runs without operator travel, got"
            f" operator_speed {sc.operator_speed!r}"
        )
    if sc.t_off is not None:
        raise HeavecompInputError(
            f"the python-control comparison keeps compensation on, got t_off {sc.t_off!r}"
        )


# --------------------------------------------------------------------------- benchmark


def compare_python_control(
    seconds: float = 700.0,
    repeats: int = 3,
    *,
    io_response: bool = True,
    scenario: Scenario | None = None,
) -> dict[str, Any]:
    """Time the ``pid-smith`` loop in heavecomp and in python-control on the same run.

    heavecomp: the compiled engine, :func:`heavecomp.simulation.kernel.run_fast`, on
    the prepared run, timed after one warm-up call (so numba's compilation or cache
    load is excluded; the first call is reported separately), and the end-to-end
    :func:`heavecomp.simulation.simulate` (preparation, run and metrics; the tuning
    and the crane-tip motion are cached after the first call, so the motion
    synthesis a cold call adds is reported separately). python-control: building the
    loop (:func:`closed_loop_system`) and simulating it with ``forced_response``
    (:func:`python_control_forced`) and with ``input_output_response``
    (:func:`python_control_io`), on the same inputs (MRU samples, crane-tip
    acceleration, gains, matrices).

    Parameters
    ----------
    seconds : float
        Run length [s] (:func:`loop_scenario`; AHC-Bench: 700 s at 100 Hz).
    repeats : int
        Timed repeats of ``forced_response`` and of ``simulate`` (medians are
        reported); heavecomp's engine, which takes milliseconds, is timed
        ``max(repeats, 9)`` times (fewer, but at least 3, if that takes over a
        second). ``input_output_response`` (about 10 s for 700 s) is timed once: its
        time is far above the timer's noise.
    io_response : bool
        Also run (and time) ``input_output_response``.
    scenario : Scenario or None
        Another run to compare (default :func:`loop_scenario`); no operator travel,
        no switch-off, and no nonlinearity may act in it.

    Returns
    -------
    dict
        Wall times [s] (``heavecomp_s``, ``heavecomp_first_call_s``,
        ``heavecomp_simulate_s``, ``heavecomp_motion_synthesis_s``,
        ``python_control_build_s``, ``python_control_forced_response_s``,
        ``python_control_input_output_response_s``), the ratios
        ``ratio_vs_python_control`` (python-control's faster way over heavecomp's engine),
        ``ratio_vs_python_control_forced_response`` and
        ``ratio_vs_python_control_input_output_response``, the largest output
        differences ``max_abs_diff_vs_python_control`` (hook displacement y [m], both
        ways), ``max_abs_diff_v_vs_python_control`` [m/s],
        ``max_abs_diff_u_vs_python_control`` [-], per way
        ``max_abs_diff_forced_response_m`` and ``max_abs_diff_input_output_response_m``,
        the linearity checks of :func:`linearity_report`, and what was run. Entries of
        a skipped ``input_output_response`` are None.

    Raises
    ------
    HeavecompInputError
        If python-control is not installed, the arguments are out of range, or a
        nonlinearity acts in the run.
    """
    ct = _control()
    from heavecomp.motion import synthesize_tip_motion
    from heavecomp.simulation.kernel import run_fast
    from heavecomp.simulation.run import simulate

    repeats = require_repeats("repeats", repeats)
    sc = loop_scenario(seconds) if scenario is None else scenario
    _require_supported(sc)
    setup = prepare(sc, CONTROLLER)
    t0 = time.perf_counter()
    traces = run_fast(setup)
    first_s = time.perf_counter() - t0
    linearity_report(setup, traces)  # before timing python-control: fail fast
    hc_s, traces = median_time(lambda: run_fast(setup), max(repeats, 9), budget_s=1.0)
    sim_s, _ = median_time(lambda: simulate(sc, CONTROLLER), repeats)
    mo = setup.motion
    synth_s, _ = median_time(lambda: synthesize_tip_motion(
        sc.sea, sc.seed, sc.system.dt, setup.n, sc.system.mru.noise_std, mo.preview,
        sc.system.vessel), 1)
    build_s, (system, _) = median_time(lambda: closed_loop_system(setup), repeats)
    fr_s, fr = median_time(lambda: python_control_forced(setup), repeats)
    checks = linearity_report(setup, traces, fr.y_pred)
    responses = {"forced_response": fr}
    io_s = None
    if io_response:
        io_s, responses["input_output_response"] = median_time(
            lambda: python_control_io(setup), 1
        )

    def diff(name: str) -> float:
        ours = getattr(traces, name)
        return max(float(np.max(np.abs(ours - getattr(r, name)))) for r in responses.values())

    dy = {k: float(np.max(np.abs(traces.y - r.y))) for k, r in responses.items()}
    best = min(t for t in (fr_s, io_s) if t is not None)
    dead = setup.drive.dead_time
    return {
        "benchmark": "pid-smith closed loop, heavecomp vs python-control",
        "scenario": "AHC-Bench S4, " + _describe(sc) if scenario is None else _describe(sc),
        "controller": CONTROLLER,
        "samples": setup.n,
        "dead_time_samples": dead.whole,
        "dead_time_fraction": dead.fraction,
        "repeats": repeats,
        "heavecomp_version": __version__,
        "python_control_version": ct.__version__,
        "python_control_states": int(system.nstates),
        "heavecomp_s": hc_s,
        "heavecomp_first_call_s": first_s,
        "heavecomp_simulate_s": sim_s,
        "heavecomp_motion_synthesis_s": synth_s,
        "python_control_build_s": build_s,
        "python_control_forced_response_s": fr_s,
        "python_control_input_output_response_s": io_s,
        "ratio_vs_python_control": best / hc_s,
        "ratio_vs_python_control_forced_response": fr_s / hc_s,
        "ratio_vs_python_control_input_output_response": None if io_s is None else io_s / hc_s,
        "max_abs_diff_vs_python_control": max(dy.values()),
        "max_abs_diff_v_vs_python_control": diff("v"),
        "max_abs_diff_u_vs_python_control": diff("u"),
        "max_abs_diff_forced_response_m": dy["forced_response"],
        "max_abs_diff_input_output_response_m": dy.get("input_output_response"),
        **checks,
        "timing_note": (
            "heavecomp_s: compiled engine (run_fast) on the prepared run, after a warm-up"
            " call (numba compilation excluded, heavecomp_first_call_s includes it);"
            " heavecomp_simulate_s: simulate() end to end with the tuning and the"
            " crane-tip motion cached (a cold call adds heavecomp_motion_synthesis_s);"
            " python-control times include building the interconnection; medians of"
            f" {repeats} repeats (up to {max(repeats, 9)} for run_fast, 1 for"
            " input_output_response)"
        ),
    }
