"""Parameter sweeps: run every point of a product of parameter values, gather the measured
quantities (and optionally the final fields) into one Zarr store, draw it as a regime diagram.

Python API
----------
::

    from chuteflow.sweeps import sweep, open_sweep, plot_sweep

    ds = sweep("fig4", vary={"rules.phi": "1.0:1.2:0.02"},        # or a list of values
               measures=["regime", "standoff"],                   # default: see default_measures
               overrides={"run.steps": 3000},                     # applied to the base config
               seeds=None,                                        # N: a "seed" dim of N replicas
               out="phi.zarr")                                    # None: in memory (temporary store)
    ds["regime"].sel(rules_phi=1.1).item()                        # 'detached'
    plot_sweep(ds, out="phi.png")                                 # wedge regime against phi

Arguments of :func:`sweep`: ``config`` (TOML path, scenario name, dict or Config), ``vary``
(``{key: "START:STOP:STEP" | "a,b,c" | [values]}`` or ``["key=spec", ...]``; dims of the store in
this order), ``seeds`` (replicas), ``seed`` (the sweep seed; default the config's run.seed),
``common_seed`` (the same run.seed for every point of one replica), ``overrides``, ``measures``
(names, ``"name:key=value"`` strings, :class:`Measure` objects, or ``{name: options}``),
``fields`` (True for the final depth, or a list of "depth", "surface", "solid"), ``out``,
``executor`` ("local" = default process pool, "serial", a ``distributed.Client``, a scheduler
address), ``workers`` (local pool size), ``client``/``scheduler`` (Dask), ``resume`` (skip the
points already done in ``out``; default), ``overwrite``, ``retry_failed`` (rerun failed points on
restart; default), ``max_attempts`` (per point, when workers die), ``progress``, ``on_result``
(called with each :class:`PointResult` as it is written).

Every point runs with its own ``run.seed``, derived from the sweep seed and the point's values
(:func:`point_seed`), so a sweep gives the same store whatever executor and number of workers
ran it, and however many times it was interrupted and restarted.

A sweep on a Dask cluster::

    from distributed import Client
    ds = sweep("fig3a", vary={"rules.g0": "0:6:0.5"}, measures=["surface_regime"],
               client=Client("tcp://scheduler:8786"), out="g0.zarr")

Modules: :mod:`.spec` (axes, points, seeds), :mod:`.measures` (the registry), :mod:`.runner`
(one point), :mod:`.executors`, :mod:`.store` (the layout), :mod:`.plot` (regime diagrams).
"""

from chuteflow.sweeps.core import SweepWarning, summary, sweep
from chuteflow.sweeps.executors import DaskExecutor, Executor, LocalExecutor, SerialExecutor, make_executor
from chuteflow.sweeps.measures import (Measure, PointRun, Record, default_measures, get_measure, registered_measures,
                                       register_measure, resolve_measures)
from chuteflow.sweeps.runner import PointResult, PointTask, run_point
from chuteflow.sweeps.spec import Axis, Point, SweepSpec, make_axis, parse_vary, point_seed
from chuteflow.sweeps.store import is_sweep_store, open_sweep, sweep_info


def plot_sweep(*args, **kwargs):
    """Draw a sweep store as a regime diagram (see :func:`chuteflow.sweeps.diagram.plot_sweep`)."""
    from chuteflow.sweeps.diagram import plot_sweep as _plot

    return _plot(*args, **kwargs)


__all__ = [
    "sweep", "open_sweep", "sweep_info", "is_sweep_store", "plot_sweep", "summary", "SweepWarning",
    "Axis", "Point", "SweepSpec", "make_axis", "parse_vary", "point_seed",
    "Measure", "Record", "PointRun", "register_measure", "registered_measures", "get_measure", "default_measures",
    "resolve_measures", "PointTask", "PointResult", "run_point",
    "Executor", "SerialExecutor", "LocalExecutor", "DaskExecutor", "make_executor",
]
