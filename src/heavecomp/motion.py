"""The crane-tip motion: truth, MRU measurement and the oracle's preview, from a sea.

The crane tip P's vertical motion is the sea's wave components through the vessel's
heave, roll and pitch RAOs at P's lever arms (:func:`sea_transfer`), synthesised with
random phases and randomised frequencies (:mod:`heavecomp.sea`); the MRU's output adds
its noise (and lag): white noise on each sample (AHC-Bench v2), or, with an
:class:`heavecomp.mru.InertialMRU` (``instrument``), the instrument's heave, heave rate
and acceleration outputs, its filter started :func:`heavecomp.mru.warmup` seconds before
the record on the same sea (synthesised and discarded) so that the record starts
stationary. Physics only: the simulation (:mod:`heavecomp.simulation`) and the
live simulator (:mod:`heavecomp.live.simulator`) both take their motion from here.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from heavecomp.caches import CACHES
from heavecomp.mru import InertialMRU, MRUState, mru_step, start_state, warmup
from heavecomp.sea import (
    SeaState,
    spreading_weights,
    synthesize,
    synthesize_derivatives,
    wave_components,
)
from heavecomp.vessel import CraneVessel

__all__ = [
    "TipMotion", "tip_motion", "synthesize_tip_motion", "tip_motion_chunks", "tip_components",
    "streams", "tip_spectrum", "sea_transfer", "warmed_up", "N_COMPONENTS",
]

N_COMPONENTS = 300


def streams(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """Independent generators for (sea, MRU noise) from one seed."""
    sea_ss, noise_ss = np.random.SeedSequence(seed).spawn(2)
    return np.random.default_rng(sea_ss), np.random.default_rng(noise_ss)


@dataclass(frozen=True)
class TipMotion:
    """Vertical motion of crane tip P at the controller samples t_k = k dt.

    Attributes
    ----------
    dt : float
        Sample period [s].
    z, vz, az : np.ndarray
        True displacement [m], speed [m/s] and acceleration [m/s^2].
    z_meas : np.ndarray
        MRU displacement [m]: z plus white noise, or the inertial MRU's heave output.
    preview_z, preview_vz : np.ndarray
        True displacement [m] and speed [m/s] at t_k + preview (oracle).
    preview : float
        Preview time of the oracle arrays [s].
    latency : float
        The MRU's lag: ``z_meas[k]`` measures z(t_k - latency) [s] (an inertial MRU:
        its output latency, on top of its filter's phase).
    mru_rate, mru_accel : np.ndarray or None
        The inertial MRU's heave rate [m/s] and vertical acceleration [m/s^2] outputs;
        None for a white-noise or ideal MRU.
    """

    dt: float
    z: np.ndarray
    vz: np.ndarray
    az: np.ndarray
    z_meas: np.ndarray
    preview_z: np.ndarray
    preview_vz: np.ndarray
    preview: float
    latency: float = 0.0
    mru_rate: np.ndarray | None = None
    mru_accel: np.ndarray | None = None


def tip_motion(
    sea: SeaState,
    seed: int,
    dt: float,
    n: int,
    noise_std: float,
    preview: float,
    vessel: CraneVessel | None = None,
    latency: float = 0.0,
    instrument: InertialMRU | None = None,
) -> TipMotion:
    """Synthesise the crane-tip motion for ``n`` samples (cached; arrays read-only).

    :func:`synthesize_tip_motion`, remembered in the ``"tip_motion"`` cache
    (:mod:`heavecomp.caches`, 64 runs) under every argument, with ``vessel``
    resolved first: the default vessel is part of the key like any other.

    Parameters
    ----------
    sea : SeaState
        Sea state.
    seed : int
        Seed: the same seed gives the same sea and noise for every controller.
    dt : float
        Sample period [s].
    n : int
        Number of samples [-].
    noise_std : float
        MRU noise standard deviation [m].
    preview : float
        Oracle preview time [s].
    vessel : CraneVessel or None
        Vessel (default: :meth:`CraneVessel.default`).
    latency : float
        MRU lag [s]: ``z_meas`` measures the motion this much earlier.
    instrument : InertialMRU or None
        An inertial MRU (rate 1 / ``dt``): ``z_meas``, ``mru_rate`` and ``mru_accel`` are
        its outputs, from the noise stream of :func:`streams`; ``noise_std`` and
        ``latency`` are then unused (the unit has its own). None: white noise.
    """
    return _tip_motion(sea, seed, dt, n, noise_std, preview, _vessel_or_default(vessel),
                       float(latency), instrument)


def synthesize_tip_motion(
    sea: SeaState,
    seed: int,
    dt: float,
    n: int,
    noise_std: float,
    preview: float,
    vessel: CraneVessel | None = None,
    latency: float = 0.0,
    instrument: InertialMRU | None = None,
) -> TipMotion:
    """:func:`tip_motion` without the cache: synthesised anew on every call (arrays read-only).

    Parameters as :func:`tip_motion`.
    """
    omega, c, noise_rng = tip_components(sea, seed, vessel)
    state = None if instrument is None else warmed_up(instrument, omega, c, dt, noise_rng)
    out, _ = _motion(omega, c, noise_rng, 0, dt, n, noise_std, preview, latency=latency,
                     instrument=instrument, state=state)
    for a in (out.z, out.vz, out.az, out.z_meas, out.preview_z, out.preview_vz,
              out.mru_rate, out.mru_accel):
        if a is not None:
            a.flags.writeable = False
    return out


_tip_motion = CACHES.add("tip_motion", synthesize_tip_motion, maxsize=64)


def _vessel_or_default(vessel: CraneVessel | None) -> CraneVessel:
    """``vessel``, or the default one (the same object until its cache is cleared)."""
    return CraneVessel.default() if vessel is None else vessel


def tip_components(
    sea: SeaState, seed: int, vessel: CraneVessel | None = None
) -> tuple[np.ndarray, np.ndarray, np.random.Generator]:
    """The crane-tip motion's frequencies [rad/s], complex amplitudes [m] and noise stream."""
    vessel = CraneVessel.default() if vessel is None else vessel
    sea_rng, noise_rng = streams(seed)
    comp = wave_components(sea, sea_rng, n_components=N_COMPONENTS)
    c = comp.complex_amplitude() * sea_transfer(vessel, comp.omega, sea)
    return comp.omega, c, noise_rng


def sea_transfer(vessel: CraneVessel, omega: np.ndarray, sea: SeaState) -> np.ndarray:
    """Transfer from wave amplitude to crane-tip vertical motion in ``sea`` [m/m], complex.

    Long-crested: the vessel's H_P at the sea's heading. With cos-2s spreading
    (``sea.spreading``): the modulus sqrt(sum_i w_i |H_P(omega, heading + theta_i)|^2)
    over :func:`heavecomp.sea.spreading_weights`, so that the crane-tip motion has
    exactly the short-crested sea's spectrum S(omega) int D(theta) |H_P|^2 dtheta, with
    the phase of H_P at the mean heading. The tip motion is one Gaussian output, which
    its spectrum determines completely, so one random phase per frequency (as in a
    long-crested sea) synthesises it faithfully; the motions of two different points
    (partly coherent in a short-crested sea) would need a component per direction.
    """
    if sea.spreading is None:
        return vessel.tip_transfer(omega, sea.heading)
    offsets, weights = spreading_weights(sea.spreading)
    keep = weights > 1e-12 * weights.max()
    power = np.zeros(np.shape(omega))
    for off, w in zip(offsets[keep], weights[keep], strict=True):
        power += w * np.abs(vessel.tip_transfer(omega, sea.heading + off)) ** 2
    h0 = vessel.tip_transfer(omega, sea.heading)
    mag0 = np.abs(h0)
    phase = np.where(mag0 > 0.0, h0 / np.where(mag0 > 0.0, mag0, 1.0), 1.0)
    return np.sqrt(power) * phase


def warmed_up(instrument: InertialMRU, omega: np.ndarray, c: np.ndarray, dt: float,
              noise_rng: np.random.Generator) -> MRUState:
    """The inertial MRU's state at t = 0, its filter run from rest over the warm-up.

    :func:`heavecomp.mru.warmup` seconds (rounded up to whole samples) of the same sea's
    true acceleration before the record, fed through :func:`heavecomp.mru.mru_step` from
    :func:`heavecomp.mru.start_state` (the bias drawn first), in pieces of 2^16 samples;
    the outputs are dropped. ``noise_rng`` is advanced past the warm-up's draws.
    """
    _require_rate(instrument, dt)
    k = int(np.ceil(warmup(instrument) / dt - 1e-9))
    state = start_state(instrument, noise_rng)
    for j0 in range(0, k, _WARM_PIECE):
        m = min(_WARM_PIECE, k - j0)
        az = synthesize(omega, c, (j0 - k) * dt, dt, m, derivative=2)
        _, state = mru_step(instrument, state, az, noise_rng)
    return state


_WARM_PIECE = 1 << 16


def _require_rate(instrument: InertialMRU, dt: float) -> None:
    from heavecomp._validation import HeavecompInputError

    if not isinstance(instrument, InertialMRU):
        raise HeavecompInputError(
            f"instrument must be a heavecomp.mru.InertialMRU or None, got"
            f" {type(instrument).__name__}")
    if abs(instrument.rate * dt - 1.0) > 1e-9:
        raise HeavecompInputError(
            f"the MRU's rate ({instrument.rate:g} Hz) must be 1 / dt ({1.0 / dt:g} Hz): the"
            " controller takes every MRU sample")


def _motion(omega, c, noise_rng, k0, dt, n, noise_std, preview, with_preview=True,
            latency=0.0, instrument=None, state=None) -> tuple[TipMotion, MRUState | None]:
    """Samples k0 .. k0 + n - 1, and the inertial MRU's state after them (or None)."""
    t0 = k0 * dt
    shift = preview / dt
    m = int(round(shift))
    if with_preview and abs(shift - m) < 1e-9 and m <= n:
        # a whole number of samples ahead: the preview is the motion itself, m samples on
        z, vz, az = synthesize_derivatives(omega, c, t0, dt, n + m, (0, 1, 2))
        az = az[:n].copy()
        z, pz = z[:n].copy(), z[m:].copy()
        vz, pv = vz[:n].copy(), vz[m:].copy()
    else:
        z, vz, az = (a.copy() for a in synthesize_derivatives(omega, c, t0, dt, n, (0, 1, 2)))
        if with_preview:
            pz, pv = (a.copy() for a in
                      synthesize_derivatives(omega, c, t0 + preview, dt, n, (0, 1)))
        else:
            pz = pv = np.zeros(n)
    if instrument is not None:  # the instrument's outputs, its state carried on
        out, state = mru_step(instrument, state, az, noise_rng)
        return TipMotion(dt, z, vz, az, out.heave, pz, pv, preview, instrument.latency,
                         out.heave_rate, out.accel), state
    measured = z
    if latency > 0.0:  # the MRU's output lags: it measures the motion latency earlier
        measured = synthesize_derivatives(omega, c, t0 - latency, dt, n, (0,))[0]
    z_meas = measured + noise_std * noise_rng.standard_normal(n)
    return TipMotion(dt, z, vz, az, z_meas, pz, pv, preview, float(latency)), None


def tip_motion_chunks(
    sea: SeaState,
    seed: int,
    dt: float,
    n: int,
    noise_std: float,
    preview: float,
    vessel: CraneVessel | None = None,
    chunk: int = 60000,
    with_preview: bool = True,
    latency: float = 0.0,
    instrument: InertialMRU | None = None,
) -> Iterator[tuple[int, TipMotion, float]]:
    """:func:`tip_motion` in pieces of ``chunk`` samples, for runs too long to hold.

    Yields ``(k0, motion, az_next)``: the first sample index, the motion of
    samples k0 .. k0 + len - 1 (the same numbers as :func:`tip_motion` up to
    rounding of the phases, about 1e-12 relative; the same noise exactly), and
    the true acceleration of the sample after the piece [m/s^2] (NaN after the
    last), which the plant step at the piece's end needs. ``with_preview=False``
    leaves the oracle's preview arrays zero (saves two fifths of the synthesis). An
    inertial ``instrument`` carries its state from piece to piece: its outputs are
    those of one call to the rounding of the true acceleration.
    """
    omega, c, noise_rng = tip_components(sea, seed, vessel)
    state = None if instrument is None else warmed_up(instrument, omega, c, dt, noise_rng)
    for k0 in range(0, n, chunk):
        m = min(chunk, n - k0)
        piece, state = _motion(omega, c, noise_rng, k0, dt, m, noise_std, preview,
                               with_preview, latency, instrument, state)
        after = synthesize(omega, c, (k0 + m) * dt, dt, 1, derivative=2)[0] if k0 + m < n \
            else float("nan")
        yield k0, piece, float(after)


def tip_spectrum(
    sea: SeaState, vessel: CraneVessel | None, omega: np.ndarray
) -> np.ndarray:
    """One-sided spectrum of the crane-tip vertical motion, |H_P(omega)|^2 S(omega) [m^2 s/rad]."""
    vessel = CraneVessel.default() if vessel is None else vessel
    h = sea_transfer(vessel, omega, sea)
    return np.abs(h) ** 2 * sea.density(omega)
