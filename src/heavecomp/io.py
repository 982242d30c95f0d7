"""Reading measured heave records."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from heavecomp._validation import HeavecompInputError

__all__ = ["read_heave_csv"]


def read_heave_csv(
    path: Path | str, time_column: str = "time", heave_column: str = "heave"
) -> tuple[np.ndarray, np.ndarray]:
    """Read a CSV with a header row and columns time [s] and heave [m].

    Returns
    -------
    t, z : np.ndarray
        Times [s] (strictly increasing) and heave [m].

    Raises
    ------
    HeavecompInputError
        Missing file, missing column, non-numeric or NaN values, times not increasing.
    """
    path = Path(path)
    if not path.is_file():
        raise HeavecompInputError(f"file not found: {path}; give the path of a CSV file")
    with path.open(newline="", encoding="utf-8", errors="replace") as fh:
        reader = csv.DictReader(fh)
        cols = reader.fieldnames or []
        for c in (time_column, heave_column):
            if c not in cols:
                raise HeavecompInputError(
                    f"{path}: no column {c!r} (columns: {', '.join(cols) or 'none'});"
                    " name the columns with --time-column/--heave-column"
                )
        t_list, z_list = [], []
        for i, row in enumerate(reader, start=2):
            try:
                t_list.append(float(row[time_column]))
                z_list.append(float(row[heave_column]))
            except (TypeError, ValueError):
                raise HeavecompInputError(
                    f"{path}, line {i}: {time_column}={row.get(time_column)!r},"
                    f" {heave_column}={row.get(heave_column)!r} is not a number"
                ) from None
    t, z = np.array(t_list), np.array(z_list)
    if len(t) < 4:
        raise HeavecompInputError(f"{path}: only {len(t)} data rows; need a longer record")
    bad = ~(np.isfinite(t) & np.isfinite(z))
    if bad.any():
        i = int(np.argmax(bad)) + 2
        raise HeavecompInputError(
            f"{path}, line {i}: NaN or infinite value ({int(bad.sum())} such rows);"
            " remove or fill them before predicting"
        )
    if np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0)) + 3
        raise HeavecompInputError(f"{path}, line {i}: time does not increase")
    return t, z
