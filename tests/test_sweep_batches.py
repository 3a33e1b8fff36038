"""A sweep's batches: the scenarios parsed once, a leader planned once per problem, the variants
of one structure one engine batch, each equal to its separate run bit for bit."""

import pytest
from sweep_cases import same, small_sweep

from formation.scenarios.spec.load import parse_toml, read_scenario_text
from formation.scenarios.sweep import (
    Status,
    execute,
    parse_axis,
    plan_sweep,
    run_variant,
)

# Local Dask clusters, and the sanitizer build of tests/test_boundary.py, spawn processes of
# their own: in one test process, one after another, they never crowd the machine together.
pytestmark = pytest.mark.xdist_group("processes")


def test_a_batch_equals_its_variants_run_separately():
    """Bit for bit: one batch of every variant in one worker, each variant a batch of its own
    on its own fresh worker, and each variant in this process."""
    sweep = small_sweep()
    together = execute(sweep, workers=1, batch=len(sweep.variants))
    apart = execute(sweep, workers=len(sweep.variants), batch=1)
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]
    same(together, alone)
    same(apart, alone)


def test_workers_run_the_scenarios_the_sweep_parsed(monkeypatch):
    """Each setting is parsed once, when the sweep is planned: the workers (forked after it)
    parse nothing, and a seed's variant equals its own parse."""
    from formation.scenarios.sweep import runner, variants

    sweep = small_sweep()
    assert len(sweep.scenarios) == len(sweep.variants) // 2
    for i, variant in enumerate(sweep.variants):
        data = variants.variant_data(sweep.base, sweep.axes, variant)
        assert variants.variant_scenario(sweep, i) == variants.parse_scenario(data, sweep.source)

    def refuse(*args: object) -> None:
        raise AssertionError("a variant was parsed again")

    monkeypatch.setattr(runner, "parse_scenario", refuse)
    monkeypatch.setattr(variants, "parse_scenario", refuse)
    outcomes = execute(sweep, workers=2)
    assert [o.status for o in outcomes] == [Status.OK] * len(sweep.variants), outcomes[0].error


def test_a_batch_plans_each_leader_problem_once_and_equals_its_separate_runs(monkeypatch):
    """Two follower gains of a planned scenario: one plan for both, and the same outcomes, bit
    for bit, as each variant run alone (planning its own)."""
    from formation.scenarios.jobs import pipeline
    from formation.scenarios.sweep import runner

    text, source = read_scenario_text("obstacle_optimal")
    axes = [parse_axis("followers[0].gains=[1.0, 2.0],[2.0, 2.0]")]
    sweep = plan_sweep(parse_toml(text, source), source, axes, 1)
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]
    planned = []

    def counted(scenario, **kwargs):
        planned.append(scenario.planning)
        return pipeline.plan_leader(scenario, **kwargs)

    monkeypatch.setattr(runner, "plan_leader", counted)
    together = runner.run_parsed(sweep, 0, len(sweep.variants))
    assert len(planned) == 1
    same(together, alone)
    assert all(o.status is Status.OK for o in together)
    assert together[0].final_shape_error != together[1].final_shape_error


@pytest.mark.parametrize(
    ("name", "sets", "seeds", "structures"),
    [
        # Shapes and seeds share a structure; each noise is one of its own.
        ("lines_and_arcs", ["followers[0].l=0.8,1.2", "sensing.noise_l=0,0.01"], 2, 2),
        # Switching followers hold their shape in their memory: a structure per shape.
        ("obstacle_line", ["followers[0].l=0.9,1.1", "followers[3].l=[1.0,1.0],[1.1,1.0]"], 1, 2),
    ],
)
def test_variants_of_one_structure_are_one_engine_batch_equal_to_their_runs(
    monkeypatch, name, sets, seeds, structures
):
    """The variants of a batch went through the pipeline one by one (the formation's data,
    the simulator and the lead robot's drive rebuilt for each); now one engine batch per
    structure rolls them out, and each outcome is its separate run's, bit for bit."""
    from formation.scenarios.sweep import batched, runner

    text, source = read_scenario_text(name)
    sweep = plan_sweep(parse_toml(text, source), source, [parse_axis(s) for s in sets], seeds)
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]
    built = []
    simulator = batched.Simulator

    def counted(*args, **kwargs):
        built.append(args[0])
        return simulator(*args, **kwargs)

    monkeypatch.setattr(batched, "Simulator", counted)
    monkeypatch.setattr(runner, "run", lambda *a, **k: pytest.fail("a variant ran alone"))
    together = runner.run_parsed(sweep, 0, len(sweep.variants))
    assert len(built) == structures
    same(together, alone)
    assert all(o.status is Status.OK for o in together)
    assert len({o.final_shape_error for o in together}) > 1


def test_a_batch_the_engine_fails_runs_its_variants_alone(monkeypatch):
    """Each variant of a failed batch fails, or not, on its own, as its separate run does."""
    from formation.control.engine.simulator import Simulator
    from formation.scenarios.sweep import runner

    sweep = small_sweep()
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]

    def broken(*args, **kwargs):
        raise RuntimeError("the compiled rollout failed (status 3)")

    monkeypatch.setattr(Simulator, "run_batch", broken)
    same(runner.run_parsed(sweep, 0, len(sweep.variants)), alone)


def test_a_variant_whose_structure_cannot_be_compared_runs_alone(monkeypatch):
    from formation.scenarios.sweep import runner

    sweep = small_sweep(seeds=1)
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]

    def uncomparable(*args, **kwargs):
        raise ValueError("The truth value of an array with more than one element is ambiguous")

    monkeypatch.setattr(runner, "group_of", uncomparable)
    same(runner.run_parsed(sweep, 0, len(sweep.variants)), alone)


@pytest.mark.parametrize(
    ("name", "axes"),
    [
        ("parallel_parking", ["robot.radius=0.15,0.16", "robot.rate=50,25"]),
        ("parallel_parking", ["robot.radius=0.15,0.16", "dt=0.01,0.005"]),
        ("planned_detour", ["robot.a_max=0.4,0.3", "robot.alpha_max=1.0"]),
    ],
    ids=["rate", "dt", "a_max"],
)
def test_a_planned_batch_over_the_tracking_settings_equals_its_separate_runs(name, axes):
    """A planned leader tracks its plan at its rate, limits and step: the batch took the first
    variant's tracked commands for every variant (rows that were not their runs'; for a dt
    axis, every row failed on commands held for another step)."""
    from formation.scenarios.sweep import runner

    text, source = read_scenario_text(name)
    axes = [parse_axis(a) for a in axes]
    sweep = plan_sweep(parse_toml(text, source), source, axes, 1)
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]
    together = runner.run_parsed(sweep, 0, len(sweep.variants))
    same(together, alone)
    assert all(o.status is Status.OK for o in together), [o.error for o in together]
    assert together[0].final_shape_error != together[1].final_shape_error


def test_a_variant_whose_driven_motion_fails_runs_alone(monkeypatch):
    """A batch's driven motion that raises fails no variant: each runs, and ends, alone."""
    from formation.scenarios.sweep import runner

    sweep = small_sweep(seeds=1)
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]

    def broken(*args, **kwargs):
        raise ValueError("held commands are for steps of 0.01 s, not 0.005 s")

    monkeypatch.setattr(runner, "driven", broken)
    together = runner.run_parsed(sweep, 0, len(sweep.variants))
    same(together, alone)
    assert all(o.status is Status.OK for o in together)


def test_a_batch_builds_each_settings_formation_data_once():
    """A setting whose seeds joined another setting's group (the same data) built its data
    again for its second seed: the lookup went by the group's first formation alone. Each
    setting's formation now builds it once, and the outcomes are their separate runs'."""
    from formation.scenarios.sweep import batched, runner

    text, source = read_scenario_text("lines_and_arcs")
    axes = [parse_axis("followers[0].l=0.8,1.0,1.2"), parse_axis("sensing.noise_l=0.01")]
    sweep = plan_sweep(parse_toml(text, source), source, axes, 2)
    built = []
    data = batched.formation_data

    def counted(formation, settings):
        built.append(formation)
        return data(formation, settings)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(batched, "formation_data", counted)
        together = runner.run_parsed(sweep, 0, len(sweep.variants))
    assert len(built) == 3  # a setting each, though all three roll out as one group
    alone = [run_variant(sweep.base, sweep.source, sweep.axes, v) for v in sweep.variants]
    same(together, alone)
