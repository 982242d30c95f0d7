"""Choosing the reader: :func:`read_record` opens a file of any supported format.

The format is told from the file's first bytes (HDF5 signature), its suffix
(``.nc``) and its header line (``outz(mm)``: a Spotter log); anything else is read
as a generic CSV.
"""

from __future__ import annotations

from pathlib import Path

from heavecomp._validation import HeavecompInputError, require_path
from heavecomp.io.cdip import read_cdip_nc
from heavecomp.io.csvfile import COLUMN_OPTIONS, _read_generic_csv
from heavecomp.io.record import HeaveRecord
from heavecomp.io.spotter import read_spotter_csv

__all__ = ["read_record"]

_HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
_NETCDF3_MAGIC = b"CDF"


def read_record(
    path: Path | str, time_column: str = "time", heave_column: str = "heave",
    column_options: str = COLUMN_OPTIONS,
) -> HeaveRecord:
    """Read a heave record of any supported format.

    Parameters
    ----------
    path : Path or str
        * ``.nc`` or any HDF5 file: CDIP netCDF4 (:func:`read_cdip_nc`);
        * a CSV whose header has ``outz(mm)``: Sofar Spotter (:func:`read_spotter_csv`);
        * any other CSV (comma-, semicolon- or tab-separated, told from the header
          line; a decimal comma with ';'): generic, with a header row, ``time_column`` [s] and
          ``heave_column`` [m]; any sample rate; empty or NaN heave cells are missing
          samples (NaN, counted as gaps), rows without a time are dropped.
    time_column, heave_column : str
        Column names for the generic CSV (ignored for the instrument formats).
    column_options : str
        The options that name them, for a "no column" message (the command's own).

    Returns
    -------
    HeaveRecord

    Raises
    ------
    HeavecompInputError
        One line: missing file, unknown/unsupported format, missing column,
        non-numeric values or decreasing time in a generic CSV, no usable data.
    """
    path = require_path("the heave record", path)  # a name too long: one line, not OSError
    if not path.is_file():
        raise HeavecompInputError(f"file not found: {path}; give the path of a heave record")
    try:
        with path.open("rb") as fh:
            head = fh.read(4096)
    except OSError as exc:
        raise HeavecompInputError(f"{path}: cannot read ({exc.strerror})") from None
    if head.startswith(_HDF5_MAGIC):
        return read_cdip_nc(path)
    if path.suffix.lower() == ".nc":
        if head.startswith(_NETCDF3_MAGIC):
            raise HeavecompInputError(
                f"{path}: netCDF3 classic format is not supported; convert it to netCDF4"
            )
        raise HeavecompInputError(f"{path}: not a netCDF4/HDF5 file")
    first = head.decode("utf-8", errors="replace").splitlines()
    if first and "outz(mm)" in first[0]:
        return read_spotter_csv(path)
    return _read_generic_csv(path, time_column, heave_column, column_options=column_options)
