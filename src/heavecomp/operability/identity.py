"""Which study a folder holds: a fingerprint of everything that determines its results.

A study's identity (:func:`study_identity`) is a SHA-256 over one digest per *part*:
the rig's values (and the bytes of a RAO CSV it names), the scatter diagram's bins and
probabilities, the criteria, the controllers, the headings, the mode, the method, the
seeds, the run length, the ``both`` method's selection (boundary, sample, its seed) and
heavecomp's version. Its first :data:`ID_LENGTH` hex digits are the study id, which
every row a study writes carries (``study_id`` in ``runs/``, ``spectral.csv``,
``cells.csv``) and which ``summary.json`` and the report show.

A campaign records the identity in ``runs/_manifest.json`` when the study starts;
``--resume`` compares it and refuses a folder of another study with one line saying
which parts differ (:func:`resume_refusal`), so that ``runs/`` never holds rows of two
studies.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

__all__ = ["ID_LENGTH", "PARTS", "StudyIdentity", "study_identity", "resume_refusal"]

#: Hex digits of the short study id (32 bits: two studies written into one folder
#: collide with odds of 1 in 4e9; the manifest compares the full fingerprint).
ID_LENGTH = 8
#: The parts of a study's identity, in the order a difference is reported.
PARTS = ("rig", "scatter", "criteria", "controllers", "headings", "mode", "method", "seeds",
         "duration", "selection", "version")
#: Parts named in a refusal at most (the rest counted).
_SHOWN = 3


def _digest(value: Any) -> str:
    """16 hex digits of SHA-256 over ``value`` (JSON, keys sorted; bytes as they are)."""
    raw = value if isinstance(value, bytes) else json.dumps(
        value, sort_keys=True, separators=(",", ":"), default=str).encode()
    return hashlib.sha256(raw).hexdigest()[:16]


@dataclass(frozen=True)
class StudyIdentity:
    """A study's fingerprint, its parts' digests and what a person reads of each part.

    Attributes
    ----------
    fingerprint : str
        64 hex digits: SHA-256 over the parts' digests.
    parts : dict
        {part: 16-hex-digit digest}, a key per :data:`PARTS`.
    labels : dict
        {part: short text}, e.g. ``"rig rigA.toml"``, ``"seeds 3"``.
    """

    fingerprint: str
    parts: Mapping[str, str]
    labels: Mapping[str, str]

    @property
    def id(self) -> str:
        """The short study id (:data:`ID_LENGTH` hex digits)."""
        return self.fingerprint[:ID_LENGTH]

    def as_dict(self) -> dict[str, Any]:
        """Plain data for the manifest (read back by :meth:`from_dict`)."""
        return {"id": self.id, "fingerprint": self.fingerprint, "parts": dict(self.parts),
                "labels": dict(self.labels)}

    @classmethod
    def from_dict(cls, doc: object) -> StudyIdentity | None:
        """The identity recorded in a manifest, or None if ``doc`` is not one."""
        if not isinstance(doc, Mapping):
            return None
        fp, parts, labels = doc.get("fingerprint"), doc.get("parts"), doc.get("labels")
        if not (isinstance(fp, str) and isinstance(parts, Mapping)
                and isinstance(labels, Mapping)):
            return None
        return cls(fp, {str(k): str(v) for k, v in parts.items()},
                   {str(k): str(v) for k, v in labels.items()})

    def differences(self, other: StudyIdentity) -> list[str]:
        """The parts whose digests differ from ``other``'s, in :data:`PARTS` order."""
        names = [p for p in PARTS if self.parts.get(p) != other.parts.get(p)]
        extra = sorted((set(self.parts) ^ set(other.parts)) - set(PARTS))
        return names + extra


def study_identity(study: Any, rig: Any, *, rig_name: str = "",
                   criteria_name: str = "") -> StudyIdentity:
    """The identity of ``study`` (a :class:`~heavecomp.operability.study.Study`).

    Parameters
    ----------
    study : Study
        The study (its scatter in Tp, criteria, controllers, ...).
    rig : Rig
        Its rig as read (:func:`heavecomp.rig.load_rig`, with its source: a RAO CSV it
        names is read from the rig file's folder and its bytes hashed).
    rig_name, criteria_name : str
        How the user named the rig and criteria files ("" for the built-in ones).

    Returns
    -------
    StudyIdentity
    """
    import numpy as np

    from heavecomp import __version__

    values = rig.summary()
    values.pop("source", None)  # where the file is does not change the study
    rao: str | None = None
    if rig.vessel.raos not in ("default", "parametric", "capytaine"):
        folder = Path(rig.source).parent if rig.source else None
        try:
            rao = _digest(rig.vessel.rao_path(folder).read_bytes())
        except OSError:
            rao = None  # unreadable now: its path alone (the rig's own check said more)
    sc = study.scatter
    scatter = [np.asarray(sc.hs, dtype=float).tobytes().hex(),
               np.asarray(sc.period, dtype=float).tobytes().hex(),
               np.asarray(sc.probability, dtype=float).tobytes().hex(),
               sc.period_kind, sc.conversion]
    criteria = asdict(study.criteria)
    criteria.pop("source", None)
    headings = [float(h) for h in study.headings_deg]
    values_of = {
        "rig": [values, rao], "scatter": scatter, "criteria": criteria,
        "controllers": list(study.controllers), "headings": headings, "mode": study.mode,
        "method": study.method, "seeds": study.seeds, "duration": float(study.duration),
        "selection": [float(study.boundary), float(study.sample), int(study.sample_seed)],
        "version": __version__,
    }
    parts = {p: _digest(values_of[p]) for p in PARTS}
    from heavecomp._validation import show_path

    labels = {  # file names as the user gave them, escaped
        "rig": f"rig {show_path(rig_name)}" if rig_name else "the built-in rig",
        "scatter": f"scatter {show_path(sc.name or 'diagram')}",
        "criteria": (f"criteria {show_path(criteria_name)}" if criteria_name
                     else "the default criteria"),
        "controllers": "controllers " + ",".join(study.controllers),
        "headings": "headings " + ",".join(f"{h:g}" for h in headings) + " deg",
        "mode": f"{study.mode} mode", "method": f"--method {study.method}",
        "seeds": f"{study.seeds} seed(s)", "duration": f"runs of {study.duration:g} s",
        "selection": f"boundary {study.boundary:g}, sample {study.sample:g}"
                     f" (seed {study.sample_seed})",
        "version": f"heavecomp {__version__}",
    }
    fingerprint = hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()
    return StudyIdentity(fingerprint, parts, labels)


def _describe(identity: StudyIdentity, names: list[str],
              other: StudyIdentity | None = None) -> str:
    """The labels of parts ``names`` (at most :data:`_SHOWN`, the rest counted); a label
    the same as ``other``'s (one file name, other contents) says so."""
    shown = []
    for name in names[:_SHOWN]:
        text = identity.labels.get(name, name)
        if other is not None and text == other.labels.get(name, name):
            text += " as it is now"
        shown.append(text)  # its file names are already cut (show_path)
    more = len(names) - _SHOWN
    return ", ".join(shown) + (f" and {more} more" if more > 0 else "")


def resume_refusal(folder: Path, recorded: object, ours: StudyIdentity) -> str | None:
    """The one line refusing ``--resume`` of ``folder`` for study ``ours``, or None.

    Parameters
    ----------
    folder : Path
        The dataset's folder (``OUT/runs``), for the message.
    recorded : object
        The manifest's ``study`` entry (None: the folder records no study).
    ours : StudyIdentity
        The study to be resumed.

    Returns
    -------
    str or None
        None when ``recorded`` is ``ours``; else what differs and what to do.
    """
    from heavecomp._validation import show_path

    where = show_path(folder)
    theirs = StudyIdentity.from_dict(recorded)
    if theirs is None:
        return (f"--resume: {where} holds runs of no recorded study (written by an older"
                f" heavecomp); this is study {ours.id}: pass another --out or remove {where}")
    if theirs.fingerprint == ours.fingerprint:
        return None
    names = ours.differences(theirs)
    return (f"--resume: {where} holds study {theirs.id} ({_describe(theirs, names)}), not"
            f" this one, {ours.id} ({_describe(ours, names, theirs)}): pass another --out"
            f" or remove {where}")
