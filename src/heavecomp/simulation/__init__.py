"""Closed-loop simulation of the speed (5.1) and displacement (5.2) compensation systems.

``simulate(scenario, controller)`` runs one AHC-Bench-style run with the
compiled engine and returns a :class:`RunResult`; ``engine="reference"`` runs
the readable pure-Python loop instead (same numbers, much slower).
"""

from heavecomp.simulation.run import RunResult, simulate

__all__ = ["RunResult", "simulate"]
