"""Closed-loop simulation of the speed (5.1) and displacement (5.2) compensation systems.

``simulate(scenario, controller)`` runs one AHC-Bench-style run with the
compiled engine and returns a :class:`RunResult`; ``engine="reference"`` runs
the readable pure-Python loop instead (same numbers, much slower). ``prepare``
assembles a run without running it (its :class:`RunSetup`: the tip motion, the
controller's tuning, the true plant), for code that drives a run itself; its
traces are a :class:`Traces`.
"""

from heavecomp.simulation.run import RunResult, simulate
from heavecomp.simulation.setup import RunSetup, prepare
from heavecomp.simulation.traces import Traces

__all__ = ["RunResult", "simulate", "RunSetup", "prepare", "Traces"]
