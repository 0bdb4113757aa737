"""Batches of independent units of work, on this machine or on a Ray cluster.

A study's trials, a data set's scenes, an evaluation's sequences are each a :class:`Unit`: a pure
function of its arguments that writes its part files under an output root. :func:`run_units` runs them
with an :class:`ExecutorConfig` (``local`` processes or ``ray`` tasks), the runners skip units whose
parts exist (resumption) and gather the parts, so the results are the same whatever the executor.
Ray (the ``cluster`` extra) is imported only when the ``ray`` executor runs. docs/cluster.md.
"""

from byogg.parallel.batch import run_units
from byogg.parallel.config import DATA_MODES, EXECUTORS, ExecutorConfig
from byogg.parallel.units import Unit, marker_exists

__all__ = ["DATA_MODES", "EXECUTORS", "ExecutorConfig", "Unit", "marker_exists", "run_units"]
