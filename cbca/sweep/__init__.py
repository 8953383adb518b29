"""``cbca sweep``: vary scenario values over grids and random ranges, or search for the worst.

>>> from cbca.sweep import SweepOptions, run_sweep  # doctest: +SKIP
>>> run_sweep("scenarios/paper-4.6.1-noncooperative.toml",  # doctest: +SKIP
...           SweepOptions(grid=["agents[0].strategy.T0=0.25:2.0:8"]))

:mod:`cbca.sweep.spec` parses ``--grid``/``--random`` and checks the key paths against the
scenario; :mod:`cbca.sweep.engine` generates and evaluates the samples (in-process, in local
processes or on a Dask cluster), writes the table and the worst sample; :mod:`cbca.sweep.
falsify` searches the box for the smallest margin; :mod:`cbca.sweep.plot` draws the minimum
distance against the swept values (matplotlib, optional).
"""

from cbca.sweep.engine import (
    DaskExecutor,
    LocalExecutor,
    Plan,
    Sample,
    SchedulerError,
    SweepOptions,
    SweepOutcome,
    evaluate_chunk,
    evaluate_sample,
    make_executor,
    make_plan,
    run_sweep,
)
from cbca.sweep.spec import Axis, SpecError, parse_grid, parse_random, resolve

__all__ = [
    "Axis",
    "DaskExecutor",
    "LocalExecutor",
    "Plan",
    "Sample",
    "SchedulerError",
    "SpecError",
    "SweepOptions",
    "SweepOutcome",
    "evaluate_chunk",
    "evaluate_sample",
    "make_executor",
    "make_plan",
    "parse_grid",
    "parse_random",
    "resolve",
    "run_sweep",
]
