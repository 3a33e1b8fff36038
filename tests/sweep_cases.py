"""What the sweep tests share: a small sweep of lines_and_arcs and the comparison of outcomes
but for their wall times."""

from dataclasses import astuple, replace
from pathlib import Path

import numpy as np

from formation.scenarios.spec.load import parse_toml, read_scenario_text
from formation.scenarios.sweep import Sweep, parse_axis, plan_sweep

TESTS = Path(__file__).parent


def small_sweep(seeds: int = 2) -> Sweep:
    """lines_and_arcs for 4 s over two sensing noises (a delay of 2 steps), ``seeds`` each."""
    text, source = read_scenario_text("lines_and_arcs")
    data = parse_toml(text, source)
    data["duration"] = 4.0
    axes = [parse_axis("sensing.noise_l=0,0.02"), parse_axis("sensing.delay=2")]
    return plan_sweep(data, source, axes, seeds)


def same(one: list, two: list) -> None:
    """Equal but for the wall time; NaN (no obstacle) equals NaN."""
    np.testing.assert_equal(
        [astuple(replace(o, wall_time_s=0.0)) for o in one],
        [astuple(replace(o, wall_time_s=0.0)) for o in two],
    )
