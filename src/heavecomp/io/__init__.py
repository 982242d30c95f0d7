"""Reading measured heave records: generic CSV, CDIP netCDF and Sofar Spotter logs.

:func:`read_record` opens any of the supported formats and returns a
:class:`HeaveRecord`: times [s], heave [m] with NaN where a sample is missing, the
nominal sample period and the list of what the reader did to the raw file
(``notes``). Nothing is resampled or interpolated: a missing sample is NaN, a
jump in the time stamps stays a jump, and both count as gaps
(:attr:`HeaveRecord.gaps`); :meth:`HeaveRecord.segments` gives the clean runs in
between. A file too big for the memory budget (:mod:`heavecomp._budget`, at
:data:`heavecomp.io.record.READ_BYTES_PER_SAMPLE` per sample) is refused before it is
read. io reads files and does not judge motion: whether a record is plausible (the
MRU gate, flat records, its sample rate) is decided above it, by
:func:`heavecomp.simulation.measured.screen_record`.

Formats
-------
* Generic CSV (:func:`read_heave_csv` for the strict two-column form, any
  sample rate): a header row, a time column [s] and a heave column [m]; UTF-8, a
  byte-order mark skipped.
* CDIP / Datawell netCDF4 (:func:`read_cdip_nc`, needs ``h5py``:
  ``pip install "heavecomp[data]"``).
* Sofar Spotter ``FLT`` displacement log (:func:`read_spotter_csv`).

Modules
-------
* :mod:`heavecomp.io.record`: :class:`HeaveRecord`, the nominal sample period
  and the gap note every reader ends with.
* :mod:`heavecomp.io.csvfile`: the one CSV reader (the parsing primitives and
  the generic time/heave CSV).
* :mod:`heavecomp.io.cdip`: CDIP netCDF4 (h5py, imported on first use).
* :mod:`heavecomp.io.spotter`: Sofar Spotter ``FLT`` logs, on the CSV primitives.
* :mod:`heavecomp.io.dispatch`: :func:`read_record`, which picks the reader.
"""

from __future__ import annotations

from heavecomp.io.cdip import read_cdip_nc
from heavecomp.io.csvfile import read_heave_csv
from heavecomp.io.dispatch import read_record
from heavecomp.io.record import GAP_FACTOR, HeaveRecord
from heavecomp.io.spotter import SPOTTER_STARTUP_WINDOW_S, read_spotter_csv

__all__ = [
    "HeaveRecord",
    "read_heave_csv",
    "read_record",
    "read_cdip_nc",
    "read_spotter_csv",
    "GAP_FACTOR",
    "SPOTTER_STARTUP_WINDOW_S",
]
