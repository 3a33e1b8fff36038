"""A built-in's rollout as the exported controller replays it (``formation codegen --scenario``):
the same rollout ``formation run`` makes, recorded tick by tick."""

from formation.control.engine.replay import Recording, ReplayError, record
from formation.control.engine.simulator import Simulator
from formation.scenarios.jobs.observer import driven
from formation.scenarios.jobs.pipeline import leader_motion
from formation.scenarios.spec.errors import ScenarioError
from formation.scenarios.spec.scenario import Scenario


def scenario_recording(scenario: Scenario) -> Recording:
    """Plan the leader if need be, roll the scenario out and record its ticks; raises
    ScenarioError for a scenario the replay cannot take (its structure or shapes change in the
    run, or its followers estimate their leaders' velocities)."""
    for key, present in (
        ("faults", scenario.faults),
        ("transitions", scenario.transitions),
        ("changes", scenario.changes),
    ):
        if present:
            raise ScenarioError(
                scenario.source, key, "a replay takes a formation that keeps its shape"
            )
    given, _ = leader_motion(scenario)
    motion = driven(scenario, given)
    simulator = Simulator(scenario.formation, scenario.loop_settings)
    trajectory = simulator.run(motion, scenario.initial_poses(), scenario.dt, scenario.steps)
    try:
        return record(simulator, motion, trajectory, scenario.dt)
    except ReplayError as e:
        raise ScenarioError(scenario.source, e.key, e.message) from None
