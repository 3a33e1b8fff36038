"""Sweeps: many rollouts of one scenario over settings and seeds, in parallel.

A sweep is the product of ``--set KEY=V1,V2,...`` axes (``KEY`` a dotted path into the scenario
file, such as ``sensing.noise_l`` or ``followers[1].gains``; values in TOML syntax) times
``seeds`` noise seeds (``sensing.seed``, set where the scenario senses with noise). Every variant
is validated before anything runs. The rollouts run in batches on local processes forked from
the sweep's (a worker per core, each starting with the engine loaded), or on the Dask cluster of
``scheduler``; in a batch, the variants of one structure (they differ in their shapes, starts or
seeds) are one batch of the engine (:mod:`.batched`). A batch whose worker was lost is run
again, and every task is a pure function of its variants, so the results do not depend on where
or how often it ran."""

from formation.scenarios.sweep.grammar import Axis, apply, dropped_keys, parse_axis
from formation.scenarios.sweep.outcome import Outcome, Status
from formation.scenarios.sweep.report import by_setting, sweep_figure, table_lines, write_csv
from formation.scenarios.sweep.runner import execute, run_variant
from formation.scenarios.sweep.variants import Sweep, Variant, plan_sweep, variant_data

__all__ = [
    "Axis",
    "Outcome",
    "Status",
    "Sweep",
    "Variant",
    "apply",
    "by_setting",
    "dropped_keys",
    "execute",
    "parse_axis",
    "plan_sweep",
    "run_variant",
    "sweep_figure",
    "table_lines",
    "variant_data",
    "write_csv",
]
