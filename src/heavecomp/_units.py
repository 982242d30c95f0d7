"""Values with units, as a user writes them in a file: ``"350 bar"``, ``"62.5 m/min"``.

:func:`to_si` converts a string with a unit to the SI unit a field documents (pint,
imported here only, the first time a string is met: ``import heavecomp`` and
``heavecomp --help`` stay fast). :func:`unit_slip` says whether a plain number looks
like a value in the everyday unit of its field (350 as a pressure in Pa is 350 bar
meant), with the threshold beyond which the number is refused.

pint's own conventions hold: ``t`` is the tonne (1000 kg), ``rev`` a revolution
(2 pi rad), ``rpm`` revolutions per minute, ``l`` and ``ml`` the litre and millilitre.
A radian is dimensionless to pint, so a unit string for a field ``per radian``
(``m^3/rad``, ``rad/s``, ``N m s/rad``) must name its angle (``rev``, ``rad``,
``rpm``, ``deg``, ``turn``, ``cycle``): ``"355 ml"`` for a motor's displacement would
otherwise be taken as 355 ml per radian, 2 pi times the motor meant.
"""

from __future__ import annotations

import math
import re
from functools import lru_cache
from typing import Any, NamedTuple

from heavecomp._validation import HeavecompInputError, quote

__all__ = ["to_si", "unit_slip", "UnitSlip", "SLIPS", "short", "example"]

#: Angle words a unit string for a field per radian must hold (see the module docstring).
_ANGLE = re.compile(r"rad|rev|rpm|deg|turn|cycle|°|r/min", re.IGNORECASE)


@lru_cache(maxsize=1)
def _registry() -> Any:
    import pint

    ureg = pint.UnitRegistry()
    ureg.define("rev = revolution")  # pint has "revolution", "turn" and "rpm", not "rev"
    return ureg


def short(x: float) -> str:
    """A number the way a person writes it: 3.5e7, 1.042, 200000."""
    text = f"{x:.4g}"
    return re.sub(r"e([+-])0*(\d)", lambda m: "e" + ("-" if m.group(1) == "-" else "")
                  + m.group(2), text)


def _pint_unit(unit: str) -> str:
    """A field's documented unit as pint reads it ("-" is dimensionless)."""
    return "dimensionless" if unit in ("-", "") else unit


def to_si(path: str, text: str, unit: str) -> float:
    """The string ``text`` (a number and a unit) of key ``path`` in the field's SI ``unit``.

    Raises
    ------
    HeavecompInputError
        One line naming ``path``, the value and the expected unit: not a quantity, an
        unknown unit, the wrong dimension, a field per radian given without an angle.
    """
    import pint

    ureg = _registry()
    kind = _KIND.get(unit, f"a value in {unit}")
    eg = _EXAMPLES.get(unit, f"1 {unit}")
    want = f'{kind}: a number in {unit} or a string such as "{eg}"'
    try:
        q = ureg.Quantity(text.strip())
    except (pint.errors.UndefinedUnitError, pint.errors.DefinitionSyntaxError) as exc:
        raise HeavecompInputError(
            f"{path}: unknown unit in {quote(text)} ({exc}); expected {want}") from None
    except Exception:  # pint's parser raises what its tokenizer meets  # noqa: BLE001
        raise HeavecompInputError(
            f"{path}: cannot read {quote(text)} as a number with a unit; expected {want}"
            ) from None
    if not isinstance(q, pint.Quantity) or q.dimensionless and unit not in ("-", ""):
        raise HeavecompInputError(
            f"{path}: {quote(text)} has no unit; expected {want}")
    if "rad" in unit and not _ANGLE.search(text):
        raise HeavecompInputError(
            f"{path}: {quote(text)} names no angle; expected {unit}: give it per revolution"
            f' or radian, e.g. "{eg}"')
    try:
        value = float(q.to(_pint_unit(unit)).magnitude)
    except pint.errors.DimensionalityError:
        raise HeavecompInputError(
            f"{path}: {quote(text)} is not {kind}; expected {want}") from None
    if not math.isfinite(value):
        raise HeavecompInputError(f"{path}: {quote(text)} is not finite; expected {want}")
    return value


#: What a quantity of each SI unit of the rig is, for messages.
_KIND = {"Pa": "a pressure", "kg": "a mass", "m/s": "a speed", "m": "a length",
         "s": "a time", "m^3/rad": "a displacement per angle", "rad/s": "a shaft speed",
         "m^3": "a volume", "Hz": "a frequency", "kg/m^3": "a density",
         "kg m^2": "a moment of inertia", "N m s/rad": "a rotary damping",
         "m^3/(s Pa)": "a leakage coefficient", "-": "a ratio"}

#: The unit strings shown in messages and in ``heavecomp init``'s comments, per SI unit.
_EXAMPLES = {"Pa": "350 bar", "kg": "200 t", "m/s": "62.5 m/min", "m^3/rad": "355 ml/rev",
             "rad/s": "2000 rpm", "m": "45 m", "s": "0.5 s", "m^3": "4 l",
             "Hz": "100 Hz", "kg/m^3": "870 kg/m^3", "kg m^2": "2700 kg m^2",
             "N m s/rad": "0.4 N m s/rad", "m^3/(s Pa)": "1e-11 m^3/(s Pa)"}


def example(unit: str) -> str:
    """A unit string accepted for a field in ``unit`` ("" for a dimensionless one)."""
    return _EXAMPLES.get(unit, "")


class UnitSlip(NamedTuple):
    """A plain number that looks like a value in its field's everyday unit.

    Attributes
    ----------
    unit : str
        The everyday unit (pint's spelling), e.g. "bar".
    factor : float
        SI value of one of it (1e5 for bar) [SI unit per unit].
    rule : str
        When a plain number is refused, for the message ("under 1 bar").
    test : Any
        ``test(value) -> bool``: True where the plain number is refused.
    """

    unit: str
    factor: float
    rule: str
    test: Any


#: The rig's fields where a unit slip is likely, and the threshold of each (a plain SI
#: number beyond it is refused with a "did you mean"):
#:
#: * pressures under 1 bar (1e5 Pa): no hydraulic drive runs below 1 bar (industrial
#:   hydraulics run at 100-420 bar); 350 means 350 bar;
#: * a rated load or a load mass under 1 t: an offshore crane's AHC drive lifts tonnes;
#:   100 means 100 t;
#: * a top hook speed above 10 m/s: AHC winches run 1-3 m/s and the worst sea's tip heave
#:   speed is about 6 m/s; 62.5 means 62.5 m/min;
#: * a motor displacement above 0.1 m^3/rad (628 l/rev, above the largest radial-piston
#:   motors): 355 means 355 ml/rev;
#: * a motor speed above 524 rad/s (5000 rpm, where piston motors stop): 2000 means
#:   2000 rpm;
#: * a chamber volume above 1 m^3 (1000 l of oil per motor): 4 means 4 l.
SLIPS: dict[str, UnitSlip] = {
    "supply_pressure": UnitSlip("bar", 1e5, "under 1 bar", lambda v: v < 1e5),
    "relief_pressure": UnitSlip("bar", 1e5, "under 1 bar", lambda v: v < 1e5),
    "bulk_modulus": UnitSlip("bar", 1e5, "under 1 bar", lambda v: v < 1e5),
    "rated_load": UnitSlip("t", 1e3, "under 1 t", lambda v: v < 1e3),
    "load_mass": UnitSlip("t", 1e3, "under 1 t", lambda v: v < 1e3),
    "max_speed": UnitSlip("m/min", 1.0 / 60.0, "over 10 m/s", lambda v: v > 10.0),
    "motor_displacement": UnitSlip("ml/rev", 1e-6 / (2.0 * math.pi), "over 0.1 m^3/rad"
                                   " (628 l/rev)", lambda v: v > 0.1),
    "max_motor_speed": UnitSlip("rpm", 2.0 * math.pi / 60.0, "over 524 rad/s (5000 rpm)",
                                lambda v: v > 5000.0 * 2.0 * math.pi / 60.0),
    "chamber_volume": UnitSlip("l", 1e-3, "over 1 m^3 (1000 l)", lambda v: v > 1.0),
}


def unit_slip(path: str, name: str, value: float, unit: str,
              lo: float, hi: float) -> HeavecompInputError | None:
    """The refusal of a plain number ``value`` [``unit``] of field ``name`` that looks like
    a unit slip (:data:`SLIPS`), or None.

    The "did you mean" names the everyday unit where the number in it lies in the field's
    range [``lo``, ``hi``]; else the line says how to give the unit.
    """
    slip = SLIPS.get(name)
    if slip is None or not value > 0.0 or not slip.test(value):  # <= 0: the range's line
        return None
    meant = value * slip.factor
    head = (f"{path}: {short(value)} {unit} is {slip.rule}, implausible (a plain number is"
            f" in {unit})")
    if lo <= meant <= hi:
        return HeavecompInputError(
            f'{head}: did you mean "{short(value)} {slip.unit}" ({short(meant)} {unit})?')
    return HeavecompInputError(f'{head}; give the unit in a string, e.g. "{example(unit)}"')
