"""Digests of ten AHC-Bench v2 runs, pinned to 12 significant digits (issue 18).

A refactoring of the engine, the controllers' period, the plant step or the way a
system is assembled must leave every run's numbers as they were: S4 (Hs 2 m, Tp 8 s),
seed 0, the paper's four controllers and ``recommended``, both modes, on the compiled
engine. Each run is pinned by its accuracy (Pc or Hc) and by three sums over its
full-rate traces (spool command, winch displacement, |winch speed|), which any change
of a single sample beyond rounding would move. These are regression pins of the code
as it was when they were recorded (2026-12-22, after issue 17), not references: the
references are in the tests of each module.
"""

from __future__ import annotations

import numpy as np
import pytest

from heavecomp.scenarios import AHC_BENCH, bench_scenario
from heavecomp.simulation import simulate

PINNED = {
    ('displacement', 'pid'): ('3.514975989135e-01', '-1.371974419078e+03',
        '4.444178248551e+01', '1.178341052064e+04'),
    ('displacement', 'pid-smith'): ('5.772981926158e-01', '-3.721949196734e+03',
        '1.445899515497e+03', '1.167307933198e+04'),
    ('displacement', 'pid-smith-ar'): ('9.624379627878e-01', '-1.435108843217e+03',
        '1.675664971039e+02', '1.067216636773e+04'),
    ('displacement', 'oracle'): ('9.963745498656e-01', '-1.335792570045e+03',
        '1.100254603317e+02', '1.019699666980e+04'),
    ('displacement', 'recommended'): ('9.705923715234e-01', '-1.341458035467e+03',
        '1.110022289431e+02', '1.021842957529e+04'),
    ('speed', 'pid'): ('3.377457917043e-01', '-1.347270368206e+03',
        '-1.576304900882e+02', '1.053824684135e+04'),
    ('speed', 'pid-smith'): ('3.344062405612e-01', '-1.344253850842e+03',
        '-1.597346435410e+02', '1.016529337848e+04'),
    ('speed', 'pid-smith-ar'): ('8.903189893741e-01', '-1.337057426346e+03',
        '-1.706956397638e+02', '1.010639726546e+04'),
    ('speed', 'oracle'): ('9.940448952103e-01', '-1.335766409398e+03',
        '-1.474392220703e+02', '1.020940007444e+04'),
    ('speed', 'recommended'): ('9.551637424234e-01', '-1.340787025375e+03',
        '-1.039904363003e+02', '1.020603031407e+04'),
}


@pytest.mark.parametrize("mode, name", sorted(PINNED))
def test_run_digest_is_unchanged(mode: str, name: str) -> None:
    r = simulate(bench_scenario(AHC_BENCH.cases[3], mode, 0), name, keep_traces=True)
    tr = r.traces
    got = (f"{r.metrics.accuracy:.12e}", f"{float(np.sum(tr.u)):.12e}",
           f"{float(np.sum(tr.y)):.12e}", f"{float(np.sum(np.abs(tr.v))):.12e}")
    assert got == PINNED[(mode, name)]
