"""A re-solve every 0.1 s, summed 0.1 at a time, falls a rounding off the 10 ms sample it was
observed at (0.1 + 0.1 + 0.1 = 0.30000000000000004, 30 × 0.01 = 0.3): the new plan was in
force only from just after that sample, so the leader tracked the old plan's pose at its first
tick and the new one's a tick later (in 238 of crossing_walk's 400 pieces at 10 Hz, feedforward
jumps of up to 0.59 m/s). Each plan is now in force from the sample its leader was observed at."""

import numpy as np

from formation.scenarios.jobs.pipeline import plan_leader
from formation.scenarios.spec.load import parse_toml, read_scenario_text
from formation.scenarios.spec.schema import parse_scenario
from formation.scenarios.sweep.grammar import apply


def test_each_replan_is_in_force_from_the_sample_its_leader_was_observed_at():
    text, source = read_scenario_text("crossing_turn")
    data = parse_toml(text, source)
    apply(data, "planner.replan", 0.1)
    apply(data, "duration", 4.0)
    apply(data, "leader.goal", [3.0, 0.0, 0.0])
    scenario = parse_scenario(data, source)
    receding = plan_leader(scenario).receding
    assert receding is not None and len(receding.starts) > 30
    dt = scenario.dt
    for start, plan in zip(receding.starts[1:], receding.plans[1:], strict=True):
        assert start == round(start / dt) * dt  # a sample's time, bit for bit
        in_force = receding.pose_at(np.array([start]))[0]
        assert np.array_equal(in_force, plan.pose_at(np.array([0.0]))[0])
