"""The Parquet dataset of a campaign's runs: one file per finished batch, and a manifest.

A campaign (:mod:`heavecomp.operability.campaign`) writes its time-domain rows
(:data:`~heavecomp.operability.study.ROW_FIELDS`) to ``OUT/runs/``::

    OUT/runs/batch-<id>.parquet   one per finished batch, its rows sorted by run_id
    OUT/runs/_manifest.json       the study (its id and fingerprint), the finished
                                  batches and their run_ids
    OUT/runs/.lock                held (flock) while a campaign writes the folder

A batch's id is a hash of its run_ids (:func:`batch_id`), so a batch file vouches
for itself: it is valid when it reads back and its run_ids hash to its name. Both
kinds of file are written atomically (a hidden temporary name in the same folder,
fsync, :func:`os.replace`, fsync of the folder): a reader, or a campaign killed at
any moment and resumed, sees a batch whole or not at all. The manifest is an index
for people and other tools; the batch files are the truth, and :func:`scan`
rebuilds the list from them.

The manifest is named ``_manifest.json`` (not ``manifest.json``) because Parquet
readers skip names that start with ``_`` or ``.``: ``pyarrow.parquet.read_table``,
``pandas.read_parquet`` and ``dask.dataframe.read_parquet`` read ``OUT/runs/`` as
one table as it is.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from heavecomp._files import write_atomic
from heavecomp._validation import HeavecompInputError
from heavecomp.operability.study import ROW_FIELDS

__all__ = ["MANIFEST", "FORMAT", "batch_id", "batch_path", "write_batch", "read_batch",
           "scan", "write_manifest", "read_study", "read_runs", "clean_temporaries",
           "runs_dir", "warm_up"]

_LOG = logging.getLogger(__name__)

#: the manifest's file name in ``OUT/runs/``
MANIFEST = "_manifest.json"
#: the dataset's format tag (in the manifest and in each file's key-value metadata);
#: 2: rows carry their study_id, the manifest its study
FORMAT = "heavecomp-runs/2"

# Arrow types of the row fields; every other field of ROW_FIELDS is float64
_STRING_FIELDS = frozenset({"run_id", "study_id", "method", "controller", "mode"})
_INT_FIELDS = frozenset({"i_hs", "j_period", "seed"})


def runs_dir(out_dir: Path | str) -> Path:
    """The dataset's folder of a campaign writing to ``out_dir``: ``out_dir/runs``."""
    return Path(out_dir) / "runs"


def batch_id(run_ids: Iterable[str]) -> str:
    """A 16-hex-digit hash of a batch's run_ids (in any order: they are sorted)."""
    key = ",".join(sorted(run_ids))
    return hashlib.sha256(key.encode()).hexdigest()[:16]


def batch_path(folder: Path, bid: str) -> Path:
    """The file of batch ``bid`` in the dataset folder ``folder``."""
    return folder / f"batch-{bid}.parquet"


def _schema() -> Any:
    import pyarrow as pa

    def arrow_type(name: str) -> Any:
        if name in _STRING_FIELDS:
            return pa.string()
        if name in _INT_FIELDS:
            return pa.int64()
        return pa.float64()

    return pa.schema([pa.field(name, arrow_type(name), nullable=False) for name in ROW_FIELDS])


def warm_up() -> None:
    """Pay pyarrow's one-time costs now (~0.3 s: its first conversion imports pandas).

    A campaign calls it while its cluster starts, so that the first batch it writes
    does not seem slow.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = _schema()
    empty = pa.Table.from_pylist([], schema=schema)
    pq.write_table(empty, pa.BufferOutputStream())


def _fsync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (a no-op where folders cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_batch(folder: Path, bid: str, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Write ``rows`` (:data:`ROW_FIELDS` each) as batch ``bid``'s file, atomically.

    The rows are stored sorted by run_id; the file's key-value metadata holds the
    format, the batch id, the study id of its rows and heavecomp's version.

    Returns
    -------
    Path
        The batch file.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    from heavecomp import __version__

    ordered = sorted(rows, key=lambda r: r["run_id"])
    for row in ordered:
        if tuple(row) != ROW_FIELDS:
            raise HeavecompInputError(
                f"a row of batch {bid} has fields {tuple(row)}, expected {ROW_FIELDS}")
    studies = sorted({str(r["study_id"]) for r in ordered})
    schema = _schema().with_metadata({"format": FORMAT, "batch_id": bid,
                                      "study_id": ",".join(studies),
                                      "heavecomp_version": __version__})
    table = pa.Table.from_pylist(ordered, schema=schema)

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            pq.write_table(table, fh)
            fh.flush()
            os.fsync(fh.fileno())

    path = batch_path(folder, bid)
    write_atomic(path, write)
    _fsync_dir(folder)
    return path


def read_batch(path: Path) -> list[dict[str, Any]]:
    """The rows of one batch file, in :data:`ROW_FIELDS` order.

    Raises
    ------
    HeavecompInputError
        The file's fields are not this heavecomp's :data:`ROW_FIELDS` (a dataset
        written by another version).
    OSError, pyarrow.ArrowException
        The file cannot be read (not Parquet, truncated).
    """
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    if tuple(table.column_names) != ROW_FIELDS:
        raise HeavecompInputError(
            f"{path} has the fields {tuple(table.column_names)}, but this heavecomp writes "
            f"{ROW_FIELDS}; choose another --out")
    return table.to_pylist()


def clean_temporaries(folder: Path) -> int:
    """Remove the temporary files that a killed writer left in ``folder``; return how many.

    Only call this while holding the folder's lock (no writer is at work).
    """
    n = 0
    for pattern in (".batch-*.tmp.parquet", f".{MANIFEST}.*.tmp.json"):
        for tmp in folder.glob(pattern):
            tmp.unlink(missing_ok=True)
            n += 1
    return n


def scan(folder: Path) -> dict[str, list[dict[str, Any]]]:
    """The valid batch files of ``folder``: {batch id: its rows}.

    A file is valid when it reads back, its run_ids are unique and hash to its
    name, and none of them is in another valid file. An invalid file is renamed to
    a hidden ``.batch-<id>.parquet.invalid`` (kept, but no longer part of the
    dataset) with a warning, so that its runs are computed again.
    """
    found: dict[str, list[dict[str, Any]]] = {}
    seen: set[str] = set()
    for path in sorted(folder.glob("batch-*.parquet")):
        bid = path.name[len("batch-"):-len(".parquet")]
        try:
            rows = read_batch(path)
        except HeavecompInputError:
            raise
        except Exception as exc:  # any reader error makes the file invalid
            _set_aside(path, f"cannot be read ({type(exc).__name__}: {exc})")
            continue
        ids = [r["run_id"] for r in rows]
        if not ids or len(set(ids)) != len(ids) or batch_id(ids) != bid:
            _set_aside(path, "its run_ids do not match its name")
            continue
        if seen.intersection(ids):
            _set_aside(path, "it repeats runs of another batch file")
            continue
        seen.update(ids)
        found[bid] = rows
    return found


def _set_aside(path: Path, why: str) -> None:
    aside = path.with_name(f".{path.name}.invalid")
    os.replace(path, aside)
    _LOG.warning("%s set aside as %s: %s; its runs will be computed again", path, aside.name,
                 why)


def write_manifest(folder: Path, batches: Mapping[str, Sequence[str]],
                   study: Mapping[str, Any] | None = None) -> None:
    """Write ``folder/_manifest.json`` atomically: the study, the finished batches and
    their run_ids.

    Parameters
    ----------
    folder : Path
        The dataset's folder.
    batches : mapping
        {batch id: run_ids of the batch}.
    study : mapping, optional
        The study's identity
        (:meth:`heavecomp.operability.identity.StudyIdentity.as_dict`); None: none
        recorded (a campaign run from Python without one).
    """
    from heavecomp import __version__

    doc = {
        "format": FORMAT,
        "heavecomp_version": __version__,
        "study": None if study is None else dict(study),
        "row_fields": list(ROW_FIELDS),
        "runs": sum(len(ids) for ids in batches.values()),
        "batches": [{"id": bid, "file": batch_path(folder, bid).name,
                     "run_ids": sorted(batches[bid])} for bid in sorted(batches)],
    }
    text = json.dumps(doc, indent=1) + "\n"

    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())

    write_atomic(folder / MANIFEST, write)
    _fsync_dir(folder)


def read_study(folder: Path) -> dict[str, Any] | None:
    """The study recorded in ``folder/_manifest.json`` (None: no manifest, an unreadable
    one, or one of a campaign that recorded no study)."""
    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    study = doc.get("study") if isinstance(doc, dict) else None
    return study if isinstance(study, dict) else None


def read_runs(out_dir: Path | str) -> list[dict[str, Any]]:
    """Every row of the dataset in ``out_dir/runs/``, sorted by run_id.

    Reads the batch files themselves (a campaign still running or killed shows the
    batches that finished), in :data:`ROW_FIELDS` order.

    Raises
    ------
    HeavecompInputError
        No dataset there, or a run_id found in two files (a damaged dataset).
    """
    folder = runs_dir(out_dir)
    if not folder.is_dir():
        raise HeavecompInputError(f"{folder} does not exist; run a campaign with --out "
                                  f"{out_dir} first")
    rows: list[dict[str, Any]] = []
    for path in sorted(folder.glob("batch-*.parquet")):
        rows.extend(read_batch(path))
    rows.sort(key=lambda r: r["run_id"])
    for a, b in zip(rows, rows[1:], strict=False):
        if a["run_id"] == b["run_id"]:
            raise HeavecompInputError(
                f"{folder} holds run {a['run_id']} twice; the dataset is damaged")
    return rows
