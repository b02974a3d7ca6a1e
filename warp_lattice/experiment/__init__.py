"""The thesis's experiment (section 4): a population of lattices, run on Dask, stored resumably, reported.

    from warp_lattice.experiment import ExperimentConfig, run_experiment
    run_experiment(ExperimentConfig(counts=(4, 5, 8), seeds=(1,)), "results/")

Modules, in data-flow order: ``counts`` (the 82 node counts), ``tasks`` (configuration, one task
per run), ``batch`` (the pluggable "simulate a batch" step), ``record`` (a run -> its JSON
record, on the worker), ``cluster`` (Dask client / local cluster), ``store`` (``results/runs/``),
``runner`` (the loop), ``aggregate`` / ``engineered`` / ``dataset`` (tables, references, PCA,
correlations), ``statements`` (the thesis's claims and their criteria), ``plotting`` and
``fig_*`` / ``figures`` (figures 13-32), ``report`` (``report.md``), ``outputs`` (all of them).
"""

import importlib

_EXPORTS = {"BatchFn": "batch", "simulate_each": "batch", "THESIS_COUNTS": "counts", "parse_counts": "counts",
            "parse_seeds": "counts", "ExperimentRun": "runner", "run_experiment": "runner",
            "ResultsStore": "store", "ExperimentConfig": "tasks", "Task": "tasks"}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    """Lazy exports: ``warp-lattice --help`` must not import scipy, matplotlib or dask."""
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
