"""What the recording gives each follower's safety filter: every other robot as the driver's
``formation_around`` senses it, and the refusal of what the exported filter cannot take."""

import numpy as np
import pytest

from formation.scenarios import load_scenario
from formation.scenarios.jobs.replay import scenario_recording
from formation.scenarios.spec.errors import ScenarioError


def test_each_follower_senses_every_other_robot_with_the_command_it_last_applied():
    recording = scenario_recording(load_scenario("lines_and_arcs"))
    data, commands, measured = recording.data, recording.commands, recording.measurements
    ticks, followers = len(recording.t), data.followers
    assert recording.neighbours.shape == (ticks, followers, data.robots - 1, 5)
    rank = {int(j): n for n, j in enumerate(data.order)}
    for n in range(ticks):
        for j in range(followers):
            others = [i - 1 for i in range(1, data.robots) if i != j + 1]
            rows = recording.neighbours[n, j, 1:]
            np.testing.assert_array_equal(rows[:, :3], measured[n, others, :3])
            for row, i in zip(rows, others, strict=True):
                # Decided before this follower in the pass: this tick's; else its last.
                if rank[i] < rank[j]:
                    np.testing.assert_array_equal(row[3:], commands[n, i])
                elif n > 0:
                    np.testing.assert_array_equal(row[3:], commands[n - 1, i])
                else:
                    np.testing.assert_array_equal(row[3:], 0.0)


def test_a_moving_obstacle_filtered_between_ticks_is_refused():
    # The exported filter takes an obstacle's velocity over its tick (20 ms), the engine's
    # driver over a step (10 ms): a moving disc's would differ.
    with pytest.raises(ScenarioError) as refused:
        scenario_recording(load_scenario("crossing"))
    assert refused.value.key == "obstacles" and "over a tick" in refused.value.message
