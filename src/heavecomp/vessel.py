"""Crane-vessel motion: RAO tables and the vertical motion of the crane tip P.

Conventions (shared with ``scripts/compute_default_raos.py``, which made the shipped table):

* Body frame, right-handed: x forward, y to port, z up; origin at midships on the centre line
  in the calm waterline. Roll and pitch are small rotations about the x and y axes through the
  origin; positive roll = starboard down, positive pitch = bow down.
* Heading ``beta`` [rad]: the waves propagate towards (cos beta, sin beta) in the body frame.
  0 = following seas, pi = head seas, 0 < beta < pi = waves from starboard. AHC-Bench's
  "150 degrees relative to the bow" is ``beta = radians(150)``: waves on the starboard bow,
  30 degrees off head seas.
* Phase: a regular wave with elevation eta(t) = Re(a exp(i w t)) at the origin gives the motion
  xi(t) = Re(RAO a exp(i w t)). Long waves give heave -> 1, roll -> -i k sin(beta) (= d eta/dy)
  and pitch -> +i k cos(beta) (= -d eta/dx), with k = w^2 / g.
* Units: heave [m/m], roll and pitch [rad/m] (per metre of wave amplitude).

Vertical motion of a body point P = (x_P, y_P, z_P): for a small rotation vector
theta = (roll, pitch, yaw) the displacement of P is heave e_z + theta x r_P (plus surge and
sway), whose z component is ``heave + y_P * roll - x_P * pitch``; z_P and yaw do not enter.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from heavecomp._validation import (
    HeavecompInputError,
    quote,
    require_finite_array,
    require_positive,
)
from heavecomp.caches import CACHES

__all__ = [
    "RAO_COLUMNS",
    "RAOTable",
    "load_rao_csv",
    "default_rao_table",
    "parametric_rao",
    "parametric_rao_table",
    "CraneVessel",
]

#: Columns a RAO CSV must have (any order; extra columns are ignored).
RAO_COLUMNS = ("omega_rad_s", "heading_deg", "heave_re", "heave_im", "roll_re", "roll_im",
               "pitch_re", "pitch_im")
_HEADING_TOL = 1e-6  # [rad] tolerance on the 0 and pi ends of the heading grid


def _frozen_array(name: str, values: object, dtype: type) -> np.ndarray:
    arr = np.array(values, dtype=dtype)
    check = arr.view(float) if np.iscomplexobj(arr) else arr
    require_finite_array(name, check)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class RAOTable:
    """Heave, roll and pitch RAOs on a (heading, frequency) grid.

    Parameters
    ----------
    omega : array_like
        Wave frequencies [rad/s], 1-D, strictly increasing, > 0.
    heading : array_like
        Wave headings [rad], 1-D, strictly increasing, from 0 (following seas) to pi
        (head seas); 2 pi - beta follows by port/starboard symmetry.
    heave, roll, pitch : array_like
        Complex RAOs of shape (n_heading, n_omega): heave [m/m], roll and pitch [rad/m].
    provenance : str
        Where the numbers came from (free text).
    """

    omega: np.ndarray
    heading: np.ndarray
    heave: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    provenance: str = ""

    def __post_init__(self) -> None:
        omega = _frozen_array("RAO omega", self.omega, float)
        heading = _frozen_array("RAO heading", self.heading, float)
        for name, arr in (("omega", omega), ("heading", heading)):
            if arr.ndim != 1 or arr.size < 2:
                raise HeavecompInputError(f"RAO {name} must be 1-D with >= 2 values")
            if np.any(np.diff(arr) <= 0.0):
                raise HeavecompInputError(f"RAO {name} must be strictly increasing")
        if omega[0] <= 0.0:
            raise HeavecompInputError(f"RAO omega must be > 0 rad/s, got {omega[0]!r}")
        if abs(heading[0]) > _HEADING_TOL or abs(heading[-1] - math.pi) > _HEADING_TOL:
            raise HeavecompInputError(
                "RAO headings must run from 0 to 180 deg (0 and pi rad), got "
                f"{math.degrees(heading[0]):g}..{math.degrees(heading[-1]):g} deg; "
                "180..360 deg follow by port/starboard symmetry"
            )
        object.__setattr__(self, "omega", omega)
        object.__setattr__(self, "heading", heading)
        for name in ("heave", "roll", "pitch"):
            arr = _frozen_array(f"RAO {name}", getattr(self, name), complex)
            if arr.shape != (heading.size, omega.size):
                raise HeavecompInputError(
                    f"RAO {name} has shape {arr.shape}, expected (n_heading, n_omega) = "
                    f"({heading.size}, {omega.size})"
                )
            object.__setattr__(self, name, arr)

    def interpolate(
        self, omega: np.ndarray | float, heading: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """RAOs at the given frequencies for one heading.

        Real and imaginary parts are interpolated linearly, first in heading between the two
        neighbouring table headings, then in frequency. A heading in (pi, 2 pi) is mirrored to
        2 pi - heading with the roll sign flipped (port/starboard symmetry); any heading is
        first wrapped into [0, 2 pi). Below the first table frequency the values at
        ``omega[0]`` are held (the long-wave end, heave ~ 1); above the last one the RAOs
        are 0 (waves too short to move the vessel).

        Parameters
        ----------
        omega : array_like or float
            Frequencies [rad/s], finite.
        heading : float
            Wave heading [rad] (see the module conventions).

        Returns
        -------
        heave, roll, pitch : numpy.ndarray
            Complex arrays of the shape of ``omega``: heave [m/m], roll and pitch [rad/m].
        """
        w = require_finite_array("omega", omega)
        if np.ndim(heading) != 0:
            raise HeavecompInputError("heading must be one number [rad], not an array")
        beta = float(require_finite_array("heading", heading)) % (2.0 * math.pi)
        sign = 1.0
        if beta > math.pi:
            beta, sign = 2.0 * math.pi - beta, -1.0
        j = int(np.clip(np.searchsorted(self.heading, beta) - 1, 0, self.heading.size - 2))
        t = (beta - self.heading[j]) / (self.heading[j + 1] - self.heading[j])
        t = min(max(t, 0.0), 1.0)
        above = w > self.omega[-1]
        out = []
        for arr, s in ((self.heave, 1.0), (self.roll, sign), (self.pitch, 1.0)):
            row = (1.0 - t) * arr[j] + t * arr[j + 1]
            val = np.interp(w, self.omega, row.real) + 1j * np.interp(w, self.omega, row.imag)
            out.append(np.where(above, 0.0, s * val))
        return out[0], out[1], out[2]


#: Largest |heave RAO| [m/m] and |roll|, |pitch RAO| [rad/m] a RAO file may hold, and its
#: highest frequency [rad/s]: beyond them the numbers are not a vessel's (a real roll RAO
#: peaks at a few tenths of a rad/m; 10 rad/m, 573 deg/m, leaves room for synthetic tables).
RAO_HEAVE_MAX = 100.0
RAO_ANGLE_MAX = 10.0
RAO_OMEGA_MAX = 100.0


def _check_rao_row(where: str, lineno: int, vals: list[float]) -> None:
    """One data row of a RAO CSV within the physical bounds (one line naming the column)."""
    if not vals[0] <= RAO_OMEGA_MAX:
        raise HeavecompInputError(f"{where} line {lineno}, column {RAO_COLUMNS[0]}: {vals[0]:g}"
                                  f" rad/s is beyond {RAO_OMEGA_MAX:g} rad/s")
    for k, (bound, unit) in zip((2, 4, 6), ((RAO_HEAVE_MAX, "m/m"), (RAO_ANGLE_MAX, "rad/m"),
                                            (RAO_ANGLE_MAX, "rad/m")), strict=True):
        size = math.hypot(vals[k], vals[k + 1])
        if size > bound:
            j = k if abs(vals[k]) >= abs(vals[k + 1]) else k + 1
            shown = f"{bound:g} m/m" if unit == "m/m" else \
                f"{bound:g} rad/m = {math.degrees(bound):.0f} deg/m"
            raise HeavecompInputError(
                f"{where} line {lineno}, column {RAO_COLUMNS[j]}: {vals[j]:g} {unit} (|RAO|"
                f" {size:.4g} {unit}) is beyond the physical bound |RAO| <= {shown}")


def load_rao_csv(path: str | Path) -> RAOTable:
    """Read a RAO table from CSV.

    Format: optional leading lines starting with ``#`` (kept as provenance), one header row
    with at least the columns of :data:`RAO_COLUMNS`, then one row per (frequency, heading)
    pair of a full rectangular grid: omega [rad/s], heading [deg] from 0 to 180, and the real
    and imaginary parts of heave [m/m], roll [rad/m] and pitch [rad/m] in the phase convention
    of this module.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.

    Returns
    -------
    RAOTable

    Raises
    ------
    HeavecompInputError
        If the file is missing or unreadable, a column is missing, a value is not a finite
        number, a value is beyond its physical bound (:data:`RAO_HEAVE_MAX` m/m,
        :data:`RAO_ANGLE_MAX` rad/m, :data:`RAO_OMEGA_MAX` rad/s), or the rows do not form
        a full (heading x frequency) grid.
    """
    from heavecomp._validation import require_path

    p = require_path("the RAO file", path)  # a name too long: one line, not OSError
    where = f"RAO file {str(p)!r}"
    if not p.is_file():
        raise HeavecompInputError(
            f"{where} not found; give an existing CSV with columns {','.join(RAO_COLUMNS)}")
    try:
        text = p.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise HeavecompInputError(f"cannot read {where}: {exc}") from None
    comments = [ln[1:].strip() for ln in text if ln.startswith("#")]
    body = [(n, ln) for n, ln in enumerate(text, 1) if ln.strip() and not ln.startswith("#")]
    header = [c.strip() for c in next(csv.reader([body[0][1]]))] if body else []
    missing = [c for c in RAO_COLUMNS if c not in header]
    if missing:
        raise HeavecompInputError(f"{where} lacks column(s) {', '.join(missing)}; the header "
                                  f"row must name {','.join(RAO_COLUMNS)}")
    idx = [header.index(c) for c in RAO_COLUMNS]
    rows = []
    for lineno, fields in zip([n for n, _ in body[1:]], csv.reader(ln for _, ln in body[1:]),
                              strict=True):
        try:
            vals = [float(fields[i]) for i in idx]
        except (IndexError, ValueError):
            raise HeavecompInputError(f"{where} line {lineno}: expected {len(header)} numbers, "
                                      f"got {quote(','.join(fields))}") from None
        if not all(math.isfinite(v) for v in vals):
            raise HeavecompInputError(f"{where} line {lineno}: NaN or infinite value; every RAO "
                                      "entry must be a finite number")
        _check_rao_row(where, lineno, vals)
        rows.append(vals)
    if not rows:
        raise HeavecompInputError(f"{where} has a header row but no data rows")
    data = np.array(rows)
    omega, iw = np.unique(data[:, 0], return_inverse=True)
    hdeg, ih = np.unique(data[:, 1], return_inverse=True)
    count = np.zeros((hdeg.size, omega.size), dtype=int)
    np.add.at(count, (ih, iw), 1)
    if np.any(count != 1):
        raise HeavecompInputError(
            f"{where} is not a full grid: {int(np.sum(count == 0))} missing and "
            f"{int(np.sum(count > 1))} repeated (heading, omega) pairs for {hdeg.size} headings "
            f"x {omega.size} frequencies; give every heading at every frequency exactly once")
    grids = []
    for k in (2, 4, 6):
        arr = np.empty((hdeg.size, omega.size), dtype=complex)
        arr[ih, iw] = data[:, k] + 1j * data[:, k + 1]
        grids.append(arr)
    try:
        return RAOTable(omega, np.radians(hdeg), *grids, provenance="\n".join(comments))
    except HeavecompInputError as exc:
        raise HeavecompInputError(f"{where}: {exc}") from None


def _data_path(name: str):
    return resources.files("heavecomp") / "data" / name


@CACHES.memo("default_rao_table", maxsize=1)
def default_rao_table() -> RAOTable:
    """The shipped BEM RAO table of the default crane barge (see ``default_vessel.json``).

    Read once and shared (cache ``"default_rao_table"``, :mod:`heavecomp.caches`).
    """
    with resources.as_file(_data_path("default_vessel_raos.csv")) as path:
        return load_rao_csv(path)


def parametric_rao(
    omega: np.ndarray | float,
    heading: float,
    *,
    heave_period: float = 8.2,
    roll_period: float = 10.6,
    pitch_period: float = 7.5,
    heave_damping: float = 0.16,
    roll_damping: float = 0.10,
    pitch_damping: float = 0.12,
    draft: float = 0.0,
    g: float = 9.81,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Parametric second-order heave, roll and pitch RAOs, for users without BEM data.

    Each DOF is a damped oscillator driven by its long-wave (quasi-static) response:
    ``RAO(w) = G(w) * wn^2 / (wn^2 - w^2 + 2 i zeta wn w)`` with ``wn = 2 pi / T_n`` and the
    long-wave gains ``G = 1`` (heave follows the surface), ``G = -i k sin(beta)`` (roll = wave
    slope d eta/dy) and ``G = +i k cos(beta)`` (pitch = -d eta/dx), k = w^2 / g, times the
    optional pressure-decay factor exp(-k draft). At resonance ``|RAO| = |G| / (2 zeta)``.
    The defaults are the default barge's BEM natural periods and modal damping ratios
    (radiation damping for heave and pitch, the added 10 % for roll). Roll and pitch do not
    vanish at high frequency (|RAO| -> wn^2 / g); use ``draft`` or BEM data where that matters.

    Parameters
    ----------
    omega : array_like or float
        Frequencies [rad/s], >= 0.
    heading : float
        Wave heading [rad] (module conventions); any value, symmetry is built in.
    heave_period, roll_period, pitch_period : float
        Natural periods [s], > 0.
    heave_damping, roll_damping, pitch_damping : float
        Damping ratios [-], > 0.
    draft : float
        Depth [m] for the exp(-k draft) excitation decay; 0 disables it.
    g : float
        Gravity [m/s^2].

    Returns
    -------
    heave, roll, pitch : numpy.ndarray
        Complex RAOs of the shape of ``omega``: heave [m/m], roll and pitch [rad/m].
    """
    w = require_finite_array("omega", omega)
    if np.any(w < 0.0):
        raise HeavecompInputError("omega must be >= 0 rad/s")
    beta = float(require_finite_array("heading", heading))
    g = require_positive("g", g)
    draft = float(require_finite_array("draft", draft))
    if draft < 0.0:
        raise HeavecompInputError(f"draft must be >= 0 m, got {draft!r}")
    k = w**2 / g
    decay = np.exp(-k * draft)
    gains = (np.ones_like(k), -1j * k * math.sin(beta), 1j * k * math.cos(beta))
    specs = (("heave", heave_period, heave_damping), ("roll", roll_period, roll_damping),
             ("pitch", pitch_period, pitch_damping))
    out = []
    for gain, (name, period, zeta) in zip(gains, specs, strict=True):
        wn = 2.0 * math.pi / require_positive(f"{name}_period", period)
        zeta = require_positive(f"{name}_damping", zeta)
        out.append(gain * decay * wn**2 / (wn**2 - w**2 + 2j * zeta * wn * w))
    return out[0], out[1], out[2]


def parametric_rao_table(
    omega: np.ndarray | None = None, heading: np.ndarray | None = None, **params: float
) -> RAOTable:
    """:func:`parametric_rao` tabulated on a (heading, frequency) grid, as a :class:`RAOTable`.

    Parameters
    ----------
    omega : array_like, optional
        Frequencies [rad/s], > 0, strictly increasing; default 0.02..5.0 every 0.01 rad/s
        (above the last one the table's RAOs are 0).
    heading : array_like, optional
        Headings [rad], 0..pi, strictly increasing; default every 5 degrees.
    **params : float
        Keywords of :func:`parametric_rao` (natural periods [s], damping ratios [-],
        ``draft`` [m], ``g`` [m/s^2]).

    Returns
    -------
    RAOTable
        ``table.heave[i] == parametric_rao(table.omega, table.heading[i], **params)[0]``
        (likewise roll and pitch), with the parameters in its provenance.
    """
    w = np.linspace(0.02, 5.0, 499) if omega is None else np.asarray(omega, dtype=float)
    beta = np.radians(np.arange(0.0, 180.1, 5.0)) if heading is None else np.asarray(
        heading, dtype=float)
    rows = [parametric_rao(w, float(b), **params) for b in np.atleast_1d(beta)]
    heave, roll, pitch = (np.array([r[k] for r in rows]) for k in range(3))
    text = ", ".join(f"{k}={v:g}" for k, v in sorted(params.items()))
    return RAOTable(w, beta, heave, roll, pitch,
                    provenance=f"parametric second-order RAOs (heavecomp.vessel.parametric_rao"
                               f"{', ' + text if text else ''})")


@dataclass(frozen=True, eq=False)
class CraneVessel:
    """A crane vessel: main particulars, crane tip P and its RAOs.

    Parameters
    ----------
    name : str
        Label for reports.
    length, beam, draft : float
        Waterline length, beam and draft [m], > 0.
    mass : float
        Displacement mass [kg], > 0.
    tip_position : tuple of float
        Crane tip P = (x, y, z) [m] in the body frame (x forward, y to port, z up, origin
        midships on the waterline).
    raos : RAOTable
        Heave, roll and pitch RAOs about the body-frame origin.
    """

    name: str
    length: float
    beam: float
    draft: float
    mass: float
    tip_position: tuple[float, float, float]
    raos: RAOTable

    def __post_init__(self) -> None:
        for field in ("length", "beam", "draft", "mass"):
            object.__setattr__(self, field, require_positive(field, getattr(self, field)))
        tip = require_finite_array("tip_position", self.tip_position)
        if tip.shape != (3,):
            raise HeavecompInputError(f"tip_position must be (x, y, z) [m], got {tip.tolist()}")
        object.__setattr__(self, "tip_position", tuple(float(v) for v in tip))
        if not isinstance(self.raos, RAOTable):
            raise HeavecompInputError("raos must be a RAOTable (see heavecomp.vessel)")

    @classmethod
    def default(cls) -> CraneVessel:
        """The project's default crane barge (``data/default_vessel.json`` + BEM RAO table).

        Built once and shared (the vessel is immutable; cache ``"default_vessel"``,
        :mod:`heavecomp.caches`), so that it is one key of the caches that take a vessel.
        """
        return _default_vessel(cls)

    def tip_transfer_components(
        self, omega: np.ndarray | float, heading: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The three parts ``heave``, ``y_P * roll`` and ``-x_P * pitch`` of :meth:`tip_transfer`.

        Parameters and units as :meth:`tip_transfer`; each part is complex [m/m].
        """
        heave, roll, pitch = self.raos.interpolate(omega, heading)
        x_p, y_p, _ = self.tip_position
        return heave, y_p * roll, -x_p * pitch

    def tip_transfer(self, omega: np.ndarray | float, heading: float) -> np.ndarray:
        """Complex transfer H_P from wave elevation at the origin to the vertical motion of P.

        ``H_P = heave + y_P * roll - x_P * pitch`` (small angles, see the module docstring).

        Parameters
        ----------
        omega : array_like or float
            Frequencies [rad/s].
        heading : float
            Wave heading [rad].

        Returns
        -------
        numpy.ndarray
            Complex H_P [m/m] of the shape of ``omega``.
        """
        return sum(self.tip_transfer_components(omega, heading))


@CACHES.memo("default_vessel", maxsize=4)
def _default_vessel(cls: type[CraneVessel]) -> CraneVessel:
    """:meth:`CraneVessel.default` of class ``cls``, without the cache."""
    info = json.loads(_data_path("default_vessel.json").read_text(encoding="utf-8"))
    return cls(
        name=info["name"], length=info["length_m"], beam=info["beam_m"],
        draft=info["draft_m"], mass=info["mass_kg"],
        tip_position=tuple(info["tip_position_m"]), raos=default_rao_table(),
    )
