"""A sweep's variants: the product of its axes times its seeds, each validated before anything
runs."""

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import product
from typing import Any

from formation.scenarios.spec.errors import ScenarioError, shown
from formation.scenarios.spec.scenario import Scenario
from formation.scenarios.spec.schema import parse_scenario
from formation.scenarios.sweep.grammar import Axis, Value, apply

MAX_VARIANTS = 100_000


@dataclass(frozen=True)
class Variant:
    """One rollout of a sweep: a value per axis (in axis order) and a seed."""

    values: tuple[Value, ...]
    seed: int


def variant_data(base: dict[str, Any], axes: Sequence[Axis], variant: Variant) -> dict[str, Any]:
    """The scenario data of ``variant``: the axes' values set, and the seed where it senses."""
    data: dict[str, Any] = _copied(base)
    for axis, value in zip(axes, variant.values, strict=True):
        apply(data, axis.key, _copied(value))  # an inline table stays the axis'
    sensing = data.get("sensing")
    if isinstance(sensing, dict):
        sensing["seed"] = variant.seed
    return data


def _copied(value: Any) -> Any:
    """A copy of TOML data: its tables and arrays new, its values (strings, numbers, dates:
    immutable) shared. A third of the time of ``copy.deepcopy``, which checks every value."""
    if isinstance(value, dict):
        return {key: _copied(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_copied(item) for item in value]
    return value


@dataclass(frozen=True)
class Sweep:
    """A validated sweep of ``source``: its axes, seeds and variants (axis values vary slowest,
    then seeds), and the scenario of each setting (its first seed's), parsed once."""

    base: dict[str, Any]
    source: str
    name: str
    axes: tuple[Axis, ...]
    variants: tuple[Variant, ...]
    noisy: bool
    """Whether the scenario senses with noise, so that its seeds matter."""
    scenarios: tuple[Scenario, ...] = dataclasses.field(default=(), repr=False)


def variant_scenario(sweep: Sweep, index: int) -> Scenario:
    """The scenario of variant ``index``, as :func:`variant_data` parsed would give it: its
    setting's, with its seed."""
    variant = sweep.variants[index]
    scenario = sweep.scenarios[index * len(sweep.scenarios) // len(sweep.variants)]
    if scenario.sensing is None:
        return scenario
    return dataclasses.replace(
        scenario, sensing=dataclasses.replace(scenario.sensing, seed=variant.seed)
    )


def plan_sweep(base: dict[str, Any], source: str, axes: Sequence[Axis], seeds: int) -> Sweep:
    """Every variant of the sweep, each validated (ScenarioError names the ``--set`` value)."""
    if seeds < 1:
        raise ScenarioError("--seeds", "", f"must be at least 1 (got {seeds})")
    keys = [axis.key for axis in axes]
    twice = next((k for k in keys if keys.count(k) > 1), None)
    if twice is not None:
        raise ScenarioError("--set", twice, "is given twice; give its values in one --set")
    count = math.prod(len(axis.values) for axis in axes) * seeds
    if count > MAX_VARIANTS:
        raise ScenarioError("--set", "", f"{count} rollouts is more than {MAX_VARIANTS}")
    grid = product(*(axis.values for axis in axes))
    variants = tuple(Variant(tuple(values), s) for values in grid for s in range(seeds))
    name, noisy, scenarios = "sweep", False, []
    for variant in variants[::seeds]:
        label = ", ".join(f"{a.key}={shown(v)}" for a, v in zip(axes, variant.values, strict=True))
        try:
            scenario = parse_scenario(variant_data(base, axes, variant), source)
        except ScenarioError as e:
            raise ScenarioError(f"{source} with {label}", e.key, e.message) from None
        name, noisy = scenario.name, noisy or scenario.sensing is not None
        scenarios.append(scenario)
    return Sweep(base, source, name, tuple(axes), variants, noisy, tuple(scenarios))
