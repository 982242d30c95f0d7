"""Wave scatter diagrams: the joint probability of sea states (Hs, Tp or Tz) at a site.

A :class:`ScatterDiagram` is a grid of bin centres, significant wave height Hs [m] by
a wave period [s] (peak period Tp or mean zero-upcrossing period Tz, named by
``period_kind``), with the probability of each cell (summing to 1) and, when the
diagram was made from counts, the counts themselves.

Where diagrams come from:

* :func:`read_scatter_csv`: a CSV, as a matrix or in long form (see its docstring);
* :func:`scatter_from_record`: a long measured series of (Hs, Tp) pairs, binned;
* :func:`shipped_scatter`: the North Atlantic table of IACS Recommendation No. 34,
  shipped as package data (``heavecomp/data/iacs_rec34_north_atlantic.csv``, whose
  header and ``heavecomp/data/README.md`` give its sources and their check).

The simulations run sea states by Tp (:class:`heavecomp.sea.SeaState`); a Tz diagram is
converted with :meth:`ScatterDiagram.to_tp`, per the spectrum's definition, and
:meth:`ScatterDiagram.period_note` says which conversion was used, for outputs.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from heavecomp._validation import HeavecompInputError, quote, require_choice

__all__ = [
    "PERIOD_KINDS",
    "SHIPPED",
    "ScatterCell",
    "ScatterDiagram",
    "read_scatter_csv",
    "scatter_from_record",
    "shipped_scatter",
    "tz_over_tp",
    "write_scatter_csv",
]

PERIOD_KINDS = ("tp", "tz")
_SUM_TOL = 1e-3  # a table given as probabilities must sum to 1 within this
_NORM_TOL = 1e-9  # ScatterDiagram.probability itself sums to 1 within this

SHIPPED = {"iacs-rec34-north-atlantic": "iacs_rec34_north_atlantic.csv"}
"""Shipped diagrams: name -> file under ``heavecomp/data``."""

# DNV-RP-C205 sec. 3.5.5 (JONSWAP spectrum): Tz/Tp = 0.6673 + 0.05037 g - 0.006230 g^2
# + 0.0003341 g^3, a fit valid for 1 <= gamma < 7 (g = gamma).
_DNV_TZ_TP = (0.6673, 0.05037, -0.006230, 0.0003341)
_DNV_GAMMA_RANGE = (1.0, 7.0)


class ScatterCell(NamedTuple):
    """One cell of a scatter diagram: bin centres, probability and grid indices."""

    hs: float
    """Significant wave height, bin centre [m]."""
    period: float
    """Wave period (Tp or Tz, the diagram's ``period_kind``), bin centre [s]."""
    probability: float
    """Probability of the cell [-]."""
    i: int
    """Row index (Hs)."""
    j: int
    """Column index (period)."""


def _frozen(a: np.ndarray) -> np.ndarray:
    out = np.array(a, dtype=float, copy=True)
    out.setflags(write=False)
    return out


def _check_bins(name: str, unit: str, values: npt.ArrayLike) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1 or arr.size < 1:
        raise HeavecompInputError(f"{name} must be a 1-D array of bin centres [{unit}]")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        bad = arr[~np.isfinite(arr) | (arr <= 0.0)][0]
        raise HeavecompInputError(f"{name} bin centres must be finite and > 0 {unit}, "
                                  f"got {bad:g}")
    if arr.size > 1 and np.any(np.diff(arr) <= 0.0):
        k = int(np.flatnonzero(np.diff(arr) <= 0.0)[0])
        raise HeavecompInputError(f"{name} bin centres must increase strictly, got "
                                  f"{arr[k]:g} {unit} then {arr[k + 1]:g} {unit}")
    return arr


@dataclass(frozen=True, eq=False)
class ScatterDiagram:
    """A wave scatter diagram: probability of each (Hs, period) cell.

    Arrays are stored as read-only copies.

    Attributes
    ----------
    hs : numpy.ndarray
        Significant wave height bin centres [m], shape (n_hs,), > 0, increasing.
    period : numpy.ndarray
        Wave period bin centres [s], shape (n_t,), > 0, increasing.
    period_kind : str
        Which period ``period`` is: ``"tp"`` (spectral peak period) or ``"tz"`` (mean
        zero-upcrossing period, ``2 pi sqrt(m0/m2)``).
    probability : numpy.ndarray
        Probability of each cell [-], shape (n_hs, n_t), >= 0, summing to 1 (within
        1e-9).
    name : str
        Short name of the diagram (for outputs).
    source : str
        Where it came from: citation, file, or record.
    counts : numpy.ndarray or None
        Occurrences per cell, shape (n_hs, n_t), when the diagram was made from counts
        (they may be fractional, as in "occurrences per 100 000"); else None.
    conversion : str
        How ``period`` was obtained if it was converted (:meth:`to_tp`); "" if the
        periods are as given.
    notes : tuple of str
        What the reader did to the input (normalised counts, dropped NaNs, ...).
    """

    hs: np.ndarray
    period: np.ndarray
    period_kind: str
    probability: np.ndarray
    name: str = ""
    source: str = ""
    counts: np.ndarray | None = None
    conversion: str = ""
    notes: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        hs = _check_bins("hs", "m", self.hs)
        period = _check_bins("period", "s", self.period)
        kind = require_choice("period_kind", str(self.period_kind).lower(), PERIOD_KINDS)
        p = np.asarray(self.probability, dtype=float)
        if p.shape != (hs.size, period.size):
            raise HeavecompInputError(
                f"probability must have shape (n_hs, n_period) = ({hs.size}, {period.size}),"
                f" got {p.shape}")
        if not np.all(np.isfinite(p)) or np.any(p < 0.0):
            i, j = np.argwhere(~np.isfinite(p) | (p < 0.0))[0]
            raise HeavecompInputError(
                f"probability at hs={hs[i]:g} m, {kind}={period[j]:g} s must be finite and"
                f" >= 0, got {p[i, j]!r}")
        total = float(p.sum())
        if abs(total - 1.0) > _NORM_TOL:
            raise HeavecompInputError(
                f"probabilities must sum to 1, got {total!r}; build the diagram from counts"
                " with ScatterDiagram.from_counts to normalise them")
        object.__setattr__(self, "hs", _frozen(hs))
        object.__setattr__(self, "period", _frozen(period))
        object.__setattr__(self, "period_kind", kind)
        object.__setattr__(self, "probability", _frozen(p))
        object.__setattr__(self, "notes", tuple(self.notes))
        if self.counts is not None:
            c = np.asarray(self.counts, dtype=float)
            if c.shape != p.shape or not np.all(np.isfinite(c)) or np.any(c < 0.0):
                raise HeavecompInputError(
                    f"counts must be finite, >= 0 and of shape {p.shape}, got shape {c.shape}")
            object.__setattr__(self, "counts", _frozen(c))

    @classmethod
    def from_counts(cls, hs: npt.ArrayLike, period: npt.ArrayLike, period_kind: str,
                    counts: npt.ArrayLike, *, name: str = "", source: str = "",
                    notes: tuple[str, ...] = ()) -> ScatterDiagram:
        """A diagram from occurrences per cell (normalised to probabilities).

        Parameters
        ----------
        hs, period : array_like
            Bin centres [m] and [s].
        period_kind : str
            ``"tp"`` or ``"tz"``.
        counts : array_like
            Occurrences per cell, shape (n_hs, n_period), >= 0, not all 0.
        name, source, notes
            As the attributes.

        Returns
        -------
        ScatterDiagram
            ``probability = counts / counts.sum()``, ``counts`` kept.
        """
        c = np.asarray(counts, dtype=float)
        if c.size == 0 or not np.all(np.isfinite(c)) or np.any(c < 0.0):
            raise HeavecompInputError("counts must be finite numbers >= 0")
        if float(c.max()) > CELL_MAX:  # a sum beyond float64 would lose every cell
            raise HeavecompInputError(f"counts must be in [0, {CELL_MAX:g}] (one sea state a"
                                      f" second for 30 years), got {float(c.max()):g}")
        total = float(c.sum())
        if total <= 0.0:
            raise HeavecompInputError("counts are all 0: the diagram has no sea state")
        return cls(hs, period, period_kind, c / total, name=name, source=source, counts=c,
                   notes=(*notes, f"counts (total {total:g}) normalised to probabilities"))

    # -- the cells -------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """(n_hs, n_period)."""
        return (self.hs.size, self.period.size)

    def cells(self) -> Iterator[ScatterCell]:
        """The cells with probability > 0, row by row (increasing Hs, then period)."""
        for i, j in np.argwhere(self.probability > 0.0):
            yield ScatterCell(float(self.hs[i]), float(self.period[j]),
                              float(self.probability[i, j]), int(i), int(j))

    def hs_marginal(self) -> np.ndarray:
        """Probability of each Hs bin (row sums) [-], shape (n_hs,)."""
        return self.probability.sum(axis=1)

    def period_marginal(self) -> np.ndarray:
        """Probability of each period bin (column sums) [-], shape (n_period,)."""
        return self.probability.sum(axis=0)

    # -- periods ---------------------------------------------------------------------
    def to_tp(self, spectrum: str = "jonswap", gamma: float = 3.3,
              method: str = "dnv") -> ScatterDiagram:
        """This diagram with its periods as Tp: Tz bins converted, a Tp diagram unchanged.

        Each Tz bin centre becomes ``Tp = Tz / (Tz/Tp)`` with the ratio of
        :func:`tz_over_tp` for the spectrum the simulations will use; the probabilities
        stay with their cells. Bins stay ordered because the ratio is one number.

        Parameters
        ----------
        spectrum : str
            ``"jonswap"`` or ``"pm"`` (Pierson-Moskowitz).
        gamma : float
            JONSWAP peak enhancement [-] (ignored for ``"pm"``).
        method : str
            ``"dnv"`` (DNV-RP-C205's polynomial, the default) or ``"moments"`` (the exact
            ratio from the spectral moments of :func:`heavecomp.sea.jonswap`).

        Returns
        -------
        ScatterDiagram
            ``period_kind == "tp"``; :attr:`conversion` says what was done.
        """
        if self.period_kind == "tp":
            return self
        ratio = tz_over_tp(spectrum, gamma, method)
        return replace(self, period=self.period / ratio, period_kind="tp",
                       conversion=_conversion_text(spectrum, gamma, method, ratio))

    def period_note(self) -> str:
        """One line for outputs: which period the diagram's bins are, and any conversion."""
        if self.conversion:
            return self.conversion
        what = "peak period Tp" if self.period_kind == "tp" else "zero-upcrossing period Tz"
        return f"periods are the {what} as given (no conversion)"

    def summary(self) -> dict[str, object]:
        """Plain data for a run's JSON: name, source, grid size and period note."""
        return {"name": self.name, "source": self.source, "period_kind": self.period_kind,
                "n_hs": self.hs.size, "n_period": self.period.size,
                "cells_nonzero": int(np.count_nonzero(self.probability)),
                "period_note": self.period_note(), "notes": list(self.notes)}


def tz_over_tp(spectrum: str = "jonswap", gamma: float = 3.3, method: str = "dnv") -> float:
    """The ratio Tz/Tp of a spectrum's mean zero-upcrossing period to its peak period.

    ``Tz = 2 pi sqrt(m0/m2)`` (spectral moments ``m_n = int omega^n S domega``).

    * ``spectrum="pm"``: the closed form ``(5 pi / 4)^(-1/4) = 0.71037`` (from
      ``m0/m2 = (5/4)^(-1/2) omega_p^-2 / sqrt(pi)`` for the Pierson-Moskowitz spectrum,
      DNV-RP-C205 eq. 3.5.3); DNV-RP-C205 quotes 0.7104 after rounding.
    * ``spectrum="jonswap"``, ``method="dnv"``: DNV-RP-C205 sec. 3.5.5,
      ``Tz/Tp = 0.6673 + 0.05037 gamma - 0.006230 gamma^2 + 0.0003341 gamma^3``, a fit
      for ``1 <= gamma < 7`` (sigma_a = 0.07, sigma_b = 0.09); it is within 0.09 % of the
      exact moments for gamma in [1.5, 7) and 0.2 % off at gamma = 1 (measured in
      ``tests/test_operability_scatter.py``).
    * ``method="moments"``: the exact ratio, ``sqrt(m0/m2) omega_p``, of
      :func:`heavecomp.sea.jonswap` (or :func:`~heavecomp.sea.pierson_moskowitz`)
      integrated numerically, any gamma >= 1.

    Parameters
    ----------
    spectrum : str
        ``"jonswap"`` or ``"pm"``.
    gamma : float
        JONSWAP peak enhancement [-], in [1, 7) for ``method="dnv"``.
    method : str
        ``"dnv"`` or ``"moments"``.

    Returns
    -------
    float
        Tz/Tp [-].
    """
    spectrum = require_choice("spectrum", spectrum, ("jonswap", "pm"))
    method = require_choice("Tz->Tp method", method, ("dnv", "moments"))
    if spectrum == "pm":
        if method == "moments":
            return _moments_ratio(1.0)
        return (1.25 * math.pi) ** -0.25
    if isinstance(gamma, bool) or not isinstance(gamma, int | float) or not math.isfinite(gamma):
        raise HeavecompInputError(f"gamma must be a finite number, got {gamma!r}")
    g = float(gamma)
    if method == "moments":
        if g < 1.0:
            raise HeavecompInputError(f"gamma must be >= 1, got {gamma!r}")
        return _moments_ratio(g)
    lo, hi = _DNV_GAMMA_RANGE
    if not lo <= g < hi:
        raise HeavecompInputError(
            f"gamma must be in [1, 7) for DNV-RP-C205's Tz/Tp polynomial, got {gamma!r};"
            " use method=\"moments\" for other values")
    c0, c1, c2, c3 = _DNV_TZ_TP
    return c0 + g * (c1 + g * (c2 + g * c3))


def _moments_ratio(gamma: float) -> float:
    """sqrt(m0/m2) * omega_p of heavecomp.sea's spectrum, integrated on a fine grid.

    omega/omega_p on a geometric grid over [0.1, 2000] (40 001 points): below 0.1 the
    spectrum is exactly 0 in float64. Beyond X = 2000 the spectrum is S(X) (X/x)^5 to
    1e-13 (no peak enhancement, exp(-1.25 x^-4) = 1), so m2's tail, 3e-7 of m2, is
    added in closed form, S(X) X^3 / 2; what remains is the trapezoid error (~1e-10).
    """
    from heavecomp.sea import jonswap, pierson_moskowitz, spectral_moment

    x = np.geomspace(0.1, 2000.0, 40_001)  # omega_p = 1 rad/s: tp = 2 pi
    s = (pierson_moskowitz(x, 1.0, 2.0 * math.pi) if gamma == 1.0
         else jonswap(x, 1.0, 2.0 * math.pi, gamma))
    m2 = spectral_moment(x, s, 2) + float(s[-1]) * x[-1] ** 3 / 2.0
    return math.sqrt(spectral_moment(x, s, 0) / m2)


def _conversion_text(spectrum: str, gamma: float, method: str, ratio: float) -> str:
    if spectrum == "pm":
        law = ("Pierson-Moskowitz, closed form (5 pi/4)^(-1/4)" if method == "dnv"
               else "Pierson-Moskowitz, spectral moments m0/m2")
    elif method == "dnv":
        law = f"JONSWAP gamma = {gamma:g}, DNV-RP-C205 sec. 3.5.5 polynomial"
    else:
        law = f"JONSWAP gamma = {gamma:g}, spectral moments m0/m2"
    return f"Tp = Tz / {ratio:.4f} ({law})"


# -- CSV -------------------------------------------------------------------------------
_COUNT_WORDS = {"count", "counts", "n", "occurrence", "occurrences", "number"}
_PROB_WORDS = {"probability", "probabilities", "prob", "p", "frequency"}
_HS_WORDS = {"hs", "hm0", "h"}
_MISSING = {"", "nan", "na", "n/a", "null", "none", "-"}


def _lines(path: Path) -> list[tuple[int, list[str]]]:
    """(line number, cells) of the CSV's data lines: blank lines and # comments skipped."""
    from heavecomp._validation import require_path

    path = require_path("the scatter file", path)  # a name too long: one line, not OSError
    if path.is_dir():
        raise HeavecompInputError(f"{path} is a folder; give the scatter CSV file")
    if not path.is_file():
        raise HeavecompInputError(f"scatter file not found: {path}")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise HeavecompInputError(f"{path}: cannot read ({exc})") from None
    out = []
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            cells = next(csv.reader([line]))
        except csv.Error as exc:
            raise HeavecompInputError(f"{path}: line {n}: not CSV ({exc})") from None
        out.append((n, [c.strip() for c in cells]))
    if not out:
        raise HeavecompInputError(f"{path}: empty file; expected a header row and data rows")
    if len(out) < 2:
        raise HeavecompInputError(f"{path}: only a header row (line {out[0][0]}); no data rows")
    header = out[0][1]
    while header and not header[-1]:  # a trailing comma on the header...
        header.pop()
    for _, cells in out[1:]:  # ... and on the rows (an empty last cell stays)
        while len(cells) > len(header) and not cells[-1]:
            cells.pop()
    return out


def _number(where: str, text: str, what: str) -> float:
    """A cell as float: one line naming the place and the value for anything else."""
    if text.lower() in _MISSING:
        raise HeavecompInputError(f"{where}: missing {what} ({quote(text)}); write 0 for an empty "
                                  "cell")
    try:
        v = float(text)
    except ValueError:
        raise HeavecompInputError(f"{where}: {what} is not a number: {quote(text)}") from None
    if not math.isfinite(v):
        raise HeavecompInputError(f"{where}: {what} must be a finite number, got {quote(text)}")
    return v


def _words(text: str) -> list[str]:
    return re.findall(r"[a-z0-9]+", text.lower())


def _value_kind(where: str, word_set: set[str]) -> str | None:
    """ "count", "probability" or None (not stated) from a header's words."""
    is_count, is_prob = bool(word_set & _COUNT_WORDS), bool(word_set & _PROB_WORDS)
    if is_count and is_prob:
        raise HeavecompInputError(f"{where}: says both count and probability; say one")
    return "count" if is_count else ("probability" if is_prob else None)


def read_scatter_csv(path: Path | str, *, name: str | None = None,
                     source: str | None = None) -> ScatterDiagram:
    """Read a scatter diagram from a CSV file, as a matrix or in long form.

    Lines that start with ``#`` and blank lines are skipped anywhere (a header comment
    can hold the source); a trailing comma at the end of a line is allowed.

    **Matrix form** (detected when the header holds numbers after its first cell): the
    first row holds the period bin centres [s], the first column the Hs bin centres [m],
    and the top-left cell says which period it is, ``Tp`` or ``Tz``, and optionally what
    the cells are (``count`` or ``probability``): e.g. ``Hs/Tz count``. ::

        Hs/Tp probability,5.5,6.5,7.5
        0.5,0.02,0.05,0.01
        1.5,0.10,0.30,0.12
        ...

    **Long form**: a header row naming the columns ``hs``, ``tp`` or ``tz``, and
    ``probability`` (or ``p``) or ``count``, in any order (units may follow in brackets:
    ``hs [m]``, ``tp [s]``), then one row per cell; cells not listed are 0.

    Values are counts when the header says ``count``, probabilities when it says
    ``probability``; when it says neither, they are probabilities if they sum to 1
    within 1e-3 and counts if any value exceeds 1 (otherwise the file is refused as
    ambiguous). Counts are normalised to probabilities (and kept); probabilities must
    sum to 1 within 1e-3 and are then rescaled to sum to 1 exactly (noted).
    Rows and columns may come in any order; they are sorted by bin centre.

    Parameters
    ----------
    path : path-like
        The CSV file.
    name, source : str, optional
        Name and source of the diagram; default: the file's stem, and its path.

    Returns
    -------
    ScatterDiagram

    Raises
    ------
    HeavecompInputError
        One line naming the line and column (and the bin) of what is wrong: a missing
        or empty file, a non-numeric, NaN or negative cell, a duplicate bin, a bin <= 0,
        a ragged row, an unknown column, probabilities not summing to 1.
    """
    path = Path(path)
    rows = _lines(path)
    header = rows[0][1]
    if any(_is_number(c) for c in header[1:]):  # a long-form header has no numbers
        hs, period, kind, values, vkind = _read_matrix(path, rows)
    else:
        hs, period, kind, values, vkind = _read_long(path, rows)
    total = float(values.sum())
    if total <= 0.0:
        raise HeavecompInputError(f"{path}: every cell is 0; the diagram has no sea state")
    if vkind is None:
        if abs(total - 1.0) <= _SUM_TOL:
            vkind = "probability"
        elif float(values.max()) > 1.0:
            vkind = "count"
        else:
            raise HeavecompInputError(
                f"{path}: the cells sum to {total:.6g}, neither 1 (probabilities) nor"
                " clearly counts; say which in the header (e.g. 'Hs/Tp count', or a"
                " 'count' or 'probability' column)")
    order_h, order_t = np.argsort(hs), np.argsort(period)
    hs, period = hs[order_h], period[order_t]
    values = values[np.ix_(order_h, order_t)]
    name = path.stem if name is None else name
    source = str(path) if source is None else source
    if vkind == "count":
        return ScatterDiagram.from_counts(hs, period, kind, values, name=name, source=source)
    if abs(total - 1.0) > _SUM_TOL:
        raise HeavecompInputError(
            f"{path}: the probabilities sum to {total:.6g}, not 1 (within 1e-3); fix the"
            " table, or say 'count' in the header if these are counts")
    notes = () if total == 1.0 else (f"probabilities summed to {total:.9g}; rescaled to 1",)
    return ScatterDiagram(hs, period, kind, values / total, name=name, source=source,
                          notes=notes)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


#: Largest bin centre a scatter file may hold: Hs [m], Tp and Tz [s].
BIN_LIMITS = {"hs": 30.0, "tp": 40.0, "tz": 40.0}
#: Largest value of a cell [-]: a count of sea states, at most one a second for 30 years
#: (9.5e8; hindcasts count one per hour or three, tables per 100 000 or per 1000), so
#: that the counts' sum stays exact in float64 and far from overflow; a probability is
#: at most 1.
CELL_MAX = 1e9


def _cell_value(where: str, text: str) -> float:
    """A cell's count or probability: a number in [0, CELL_MAX], or one line (``text``
    parsed as a float, so it is echoed as it is)."""
    v = _number(where, text, "value")
    if v < 0.0:
        raise HeavecompInputError(f"{where}: negative value {text}; counts and"
                                  " probabilities are >= 0")
    if v > CELL_MAX:
        raise HeavecompInputError(
            f"{where}: value {text} is beyond any count of sea states; a count is in"
            f" [0, {CELL_MAX:g}] (one sea state a second for 30 years), a probability in"
            " [0, 1]")
    return v


def _unique(path: Path, where_of: list[str], values: list[float], what: str,
            unit: str) -> np.ndarray:
    """Bin centres, each > 0 and none twice; ``where_of[k]``: "line n, column c" of k."""
    seen: dict[float, int] = {}
    for k, v in enumerate(values):
        if v <= 0.0:
            raise HeavecompInputError(f"{path}: {where_of[k]}: {what} bin centre must be > 0"
                                      f" {unit}, got {v:g}")
        top = BIN_LIMITS.get(what.lower(), math.inf)
        if v > top:
            raise HeavecompInputError(f"{path}: {where_of[k]}: {what} bin centre must be <="
                                      f" {top:g} {unit} (a sea state), got {v:g}")
        if v in seen:
            raise HeavecompInputError(f"{path}: {where_of[k]}: duplicate {what} bin {v:g}"
                                      f" {unit} (also at {where_of[seen[v]]})")
        seen[v] = k
    return np.array(values, dtype=float)


def _read_matrix(path: Path, rows: list[tuple[int, list[str]]]
                 ) -> tuple[np.ndarray, np.ndarray, str, np.ndarray, str | None]:
    n_head, header = rows[0]
    corner = f"{path}: line {n_head}, column 1"
    words = set(_words(header[0]))
    kinds = words & set(PERIOD_KINDS)
    if len(kinds) != 1:
        raise HeavecompInputError(
            f"{corner}: the top-left cell must say which period the columns are, Tp or Tz"
            f" (e.g. 'Hs/Tz'), got {quote(header[0])}")
    kind = kinds.pop()
    vkind = _value_kind(corner, words)
    unknown = words - _COUNT_WORDS - _PROB_WORDS - _HS_WORDS - {kind, "m", "s"}
    if unknown:
        raise HeavecompInputError(f"{corner}: unknown word {quote(sorted(unknown)[0])} in"
                                  f" {quote(header[0])}; write e.g. 'Hs/{kind.capitalize()} count'")
    t_where = [f"line {n_head}, column {c + 2}" for c in range(len(header) - 1)]
    period = _unique(path, t_where, [_number(f"{path}: {w}", c, f"{kind.capitalize()} bin"
                                             " centre")
                                     for w, c in zip(t_where, header[1:], strict=True)],
                     kind.capitalize(), "s")
    hs_list, hs_where, grid = [], [], []
    for n, cells in rows[1:]:
        if len(cells) != len(header):
            raise HeavecompInputError(
                f"{path}: line {n}: {len(cells)} cells, but the header (line {n_head}) has"
                f" {len(header)}; every row is an Hs bin and one value per period")
        hs_where.append(f"line {n}, column 1")
        h = _number(f"{path}: {hs_where[-1]}", cells[0], "Hs bin centre")
        hs_list.append(h)
        row = []
        for c, text in enumerate(cells[1:]):
            where = (f"{path}: line {n}, column {c + 2} (hs={h:g} m,"
                     f" {kind}={period[c]:g} s)")
            row.append(_cell_value(where, text))
        grid.append(row)
    hs = _unique(path, hs_where, hs_list, "Hs", "m")
    return hs, period, kind, np.array(grid, dtype=float), vkind


def _read_long(path: Path, rows: list[tuple[int, list[str]]]
               ) -> tuple[np.ndarray, np.ndarray, str, np.ndarray, str | None]:
    import difflib

    n_head, header = rows[0]
    known = ["hs", "tp", "tz", "probability", "count"]
    role: dict[str, int] = {}
    vkind: str | None = None
    for c, text in enumerate(header):
        where = f"{path}: line {n_head}, column {c + 1}"
        m = re.fullmatch(r"([A-Za-z_ ]+?)\s*(?:[\[(]\s*([^\])]*)\s*[\])])?", text)
        base = (m.group(1).strip().lower() if m else text.lower())
        unit = (m.group(2) or "").strip() if m else ""
        if base in _HS_WORDS:
            key, want = "hs", "m"
        elif base in PERIOD_KINDS:
            key, want = "period", "s"
        elif base in _COUNT_WORDS or base in _PROB_WORDS:
            key, want = "value", ""
            vkind = _value_kind(where, {base})
        else:
            close = difflib.get_close_matches(base, known, n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise HeavecompInputError(
                f"{where}: unknown column {quote(text)}{hint} (a long-form scatter CSV has"
                " columns hs, tp or tz, and probability or count; a matrix has numbers"
                " after its first header cell)")
        if unit and want and unit != want:
            raise HeavecompInputError(f"{where}: column {quote(text)} must be in {want}, not"
                                      f" {unit!r}")
        if key in role:
            raise HeavecompInputError(f"{where}: a second {key} column ({quote(text)}; the first"
                                      f" is column {role[key] + 1})")
        role[key] = c
        if key == "period":
            kind = base
    for key, what in (("hs", "hs"), ("period", "tp or tz"), ("value", "probability or count")):
        if key not in role:
            raise HeavecompInputError(f"{path}: line {n_head}: no {what} column in the header"
                                      f" {quote(','.join(header))}")
    entries: dict[tuple[float, float], tuple[float, int]] = {}
    for n, cells in rows[1:]:
        if len(cells) != len(header):
            raise HeavecompInputError(f"{path}: line {n}: {len(cells)} cells, but the header"
                                      f" (line {n_head}) has {len(header)}")
        col = {k: (c, cells[c]) for k, c in role.items()}
        h = _number(f"{path}: line {n}, column {col['hs'][0] + 1}", col["hs"][1], "hs")
        t = _number(f"{path}: line {n}, column {col['period'][0] + 1}", col["period"][1], kind)
        for v_, what, unit in ((h, "hs", "m"), (t, kind, "s")):
            if v_ <= 0.0:
                raise HeavecompInputError(f"{path}: line {n}: {what} must be > 0 {unit},"
                                          f" got {v_:g}")
            if v_ > BIN_LIMITS.get(what.lower(), math.inf):
                raise HeavecompInputError(f"{path}: line {n}: {what} must be <="
                                          f" {BIN_LIMITS[what.lower()]:g} {unit} (a sea state),"
                                          f" got {v_:g}")
        where = f"{path}: line {n}, column {col['value'][0] + 1} (hs={h:g} m, {kind}={t:g} s)"
        v = _cell_value(where, col["value"][1])
        if (h, t) in entries:
            raise HeavecompInputError(f"{path}: line {n}: duplicate cell hs={h:g} m,"
                                      f" {kind}={t:g} s (also on line {entries[(h, t)][1]})")
        entries[(h, t)] = (v, n)
    hs = np.array(sorted({h for h, _ in entries}), dtype=float)
    period = np.array(sorted({t for _, t in entries}), dtype=float)
    ih = {v: i for i, v in enumerate(hs.tolist())}
    it = {v: j for j, v in enumerate(period.tolist())}
    grid = np.zeros((hs.size, period.size))
    for (h, t), (v, _) in entries.items():
        grid[ih[h], it[t]] = v
    return hs, period, kind, grid, vkind


def write_scatter_csv(diagram: ScatterDiagram, path: Path | str) -> Path:
    """Write a diagram as a matrix-form CSV that :func:`read_scatter_csv` reads back.

    Counts are written when the diagram has them, else probabilities (17 significant
    digits, so the round trip is exact); name, source, conversion and notes go in
    ``#`` comment lines.

    Parameters
    ----------
    diagram : ScatterDiagram
        The diagram.
    path : path-like
        Where to write (overwritten).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    kind = diagram.period_kind.capitalize()
    values = diagram.counts if diagram.counts is not None else diagram.probability
    vkind = "count" if diagram.counts is not None else "probability"
    lines = [f"# {line}" for line in (
        f"scatter diagram: {diagram.name}", f"source: {diagram.source}",
        f"periods: {diagram.period_note()}", *diagram.notes)]
    lines.append(f"Hs/{kind} {vkind}," + ",".join(repr(float(t)) for t in diagram.period))
    for h, row in zip(diagram.hs, values, strict=True):
        lines.append(repr(float(h)) + "," + ",".join(repr(float(v)) for v in row))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# -- measured records ----------------------------------------------------------------
def scatter_from_record(hs: npt.ArrayLike, tp: npt.ArrayLike, hs_bins: npt.ArrayLike,
                        tp_bins: npt.ArrayLike, *, period_kind: str = "tp",
                        nan_policy: str = "drop", name: str = "record",
                        source: str = "") -> ScatterDiagram:
    """A scatter diagram from a long measured series of sea states (hourly or any).

    Every (Hs, period) pair counts once: the result holds the counts per bin and their
    probabilities. Bins are given by their edges: cell (i, j) holds
    ``hs_bins[i] <= Hs < hs_bins[i+1]`` and likewise for the period, the last bin
    also holding its upper edge (:func:`numpy.histogram2d`).

    Missing values: with ``nan_policy="drop"`` (default) a pair in which either value is
    NaN is dropped, and the number dropped is stated in :attr:`ScatterDiagram.notes`;
    with ``"raise"`` any NaN is refused. A finite value outside the bins is always
    refused (the diagram would silently lose the calmest or the roughest sea states):
    widen the bins.

    Parameters
    ----------
    hs : array_like
        Significant wave heights [m], >= 0, shape (n,).
    tp : array_like
        Wave periods [s] (Tp, or Tz with ``period_kind="tz"``), > 0, shape (n,).
    hs_bins, tp_bins : array_like
        Bin edges [m] and [s], increasing, at least 2 each.
    period_kind : str
        ``"tp"`` or ``"tz"``: which period ``tp`` holds.
    nan_policy : str
        ``"drop"`` or ``"raise"``.
    name, source : str
        Name and source of the diagram.

    Returns
    -------
    ScatterDiagram
        Bin centres at the edges' midpoints, ``counts`` = records per cell.
    """
    kind = require_choice("period_kind", period_kind, PERIOD_KINDS)
    nan_policy = require_choice("nan_policy", nan_policy, ("drop", "raise"))
    h = np.asarray(hs, dtype=float).ravel()
    t = np.asarray(tp, dtype=float).ravel()
    if h.shape != t.shape:
        raise HeavecompInputError(f"hs and {kind} must have the same length, got {h.size} and"
                                  f" {t.size}")
    edges = []
    for label, unit, b in (("hs_bins", "m", hs_bins), (f"{kind}_bins", "s", tp_bins)):
        e = np.asarray(b, dtype=float)
        if e.ndim != 1 or e.size < 2 or not np.all(np.isfinite(e)) or np.any(np.diff(e) <= 0):
            raise HeavecompInputError(f"{label} must be at least 2 finite, increasing bin"
                                      f" edges [{unit}], got {np.asarray(b).tolist()!r}")
        edges.append(e)
    if np.any(np.isinf(h)) or np.any(np.isinf(t)):
        raise HeavecompInputError("the record holds infinite values; only NaN can mark a"
                                  " missing sea state")
    missing = np.isnan(h) | np.isnan(t)
    n_missing = int(np.count_nonzero(missing))
    notes: tuple[str, ...] = ()
    if n_missing:
        if nan_policy == "raise":
            k = int(np.flatnonzero(missing)[0])
            raise HeavecompInputError(
                f"the record has {n_missing} sea state(s) with NaN Hs or {kind} (first at"
                f" index {k}); drop them or pass nan_policy='drop'")
        notes = (f"{n_missing} of {h.size} records dropped (NaN Hs or {kind})",)
        h, t = h[~missing], t[~missing]
    if h.size == 0:
        raise HeavecompInputError("the record has no sea state with both Hs and the period")
    if np.any(h < 0.0) or np.any(t <= 0.0):
        raise HeavecompInputError(f"Hs must be >= 0 m and {kind} > 0 s; the record has Hs"
                                  f" down to {h.min():g} m and {kind} down to {t.min():g} s")
    for vals, e, what, unit in ((h, edges[0], "Hs", "m"), (t, edges[1], kind, "s")):
        out = (vals < e[0]) | (vals > e[-1])
        if np.any(out):
            raise HeavecompInputError(
                f"{int(np.count_nonzero(out))} of {vals.size} records lie outside the {what}"
                f" bins [{e[0]:g}, {e[-1]:g}] {unit} (from {vals.min():g} to"
                f" {vals.max():g} {unit}); widen the bins")
    counts, _, _ = np.histogram2d(h, t, bins=edges)
    centres = [0.5 * (e[1:] + e[:-1]) for e in edges]
    if np.any(centres[0] <= 0.0):
        # an Hs bin starting at 0 has centre > 0; only negative edges get here
        raise HeavecompInputError("hs_bins must start at >= 0 m")
    return ScatterDiagram.from_counts(centres[0], centres[1], kind, counts, name=name,
                                      source=source or f"{h.size} measured sea states",
                                      notes=notes)


# -- shipped data --------------------------------------------------------------------
def shipped_scatter(name: str = "iacs-rec34-north-atlantic") -> ScatterDiagram:
    """A scatter diagram shipped with heavecomp, by name (:data:`SHIPPED`).

    ``"iacs-rec34-north-atlantic"``: Table 1 of IACS Recommendation No. 34 "Standard
    Wave Data" (Rev.1, 2000, Corr. 2001), the North Atlantic (Global Wave Statistics
    areas 8, 9, 15, 16), Hs [m] by Tz [s] in 1 m x 1 s bins, occurrences per 100 000
    observations (they sum to 99 999.8 as tabulated). Its periods are Tz: convert with
    :meth:`ScatterDiagram.to_tp` before simulating.

    Parameters
    ----------
    name : str
        A key of :data:`SHIPPED`.

    Returns
    -------
    ScatterDiagram
        With ``counts`` (occurrences per 100 000) and the citation in ``source``.
    """
    from importlib import resources

    name = require_choice("shipped scatter diagram", name, SHIPPED)
    res = resources.files("heavecomp") / "data" / SHIPPED[name]
    with resources.as_file(res) as path:
        return read_scatter_csv(path, name=name, source=_SOURCES[name])


_SOURCES = {
    "iacs-rec34-north-atlantic": (
        "IACS Recommendation No. 34 'Standard Wave Data' (1992, Rev.1 June 2000, Corr."
        " Nov. 2001), Table 1: North Atlantic, occurrences per 100 000 observations,"
        " derived from BMT Global Wave Statistics (1986), areas 8, 9, 15, 16"),
}
