"""A run's outcome is its own, whatever its process solved before. A process shares its
planner's solvers across runs (:mod:`formation.planner.builds`), and a Fatrop solve that
fails left state in its solver's CasADi memory: crossing_walk's seed 50 at 5 Hz came out
differently after seed 47 at 10 Hz (22 of whose 385 Fatrop solves fail) than alone, so the
Monte-Carlo's outcomes hung on which of its workers had run which batch before. A solver
whose Fatrop solve failed is now made anew."""

import copy
from dataclasses import replace
from pathlib import Path

from formation.planner import builds
from formation.scenarios.spec.load import parse_toml
from formation.scenarios.spec.schema import parse_scenario
from formation.scenarios.sweep import Outcome
from formation.scenarios.sweep.grammar import apply
from formation.scenarios.sweep.runner import run_scenario

WALK = Path(__file__).parents[1] / "benchmarks" / "crossing_walk.toml"


def _crossing(rate_hz: float, seed: int) -> Outcome:
    data = copy.deepcopy(parse_toml(WALK.read_text(), str(WALK)))
    apply(data, "planner.replan", 1.0 / rate_hz)
    apply(data, "obstacles[0].walk.seed", seed)
    return replace(run_scenario(parse_scenario(data, str(WALK))), wall_time_s=0.0)


def test_a_run_comes_out_the_same_after_runs_whose_fatrop_solves_failed(monkeypatch):
    renewed = []
    renew = builds.Built.renew
    monkeypatch.setattr(builds.Built, "renew", lambda built: renewed.append(renew(built)))
    builds.solver.cache_clear()
    alone = _crossing(5.0, 50)
    builds.solver.cache_clear()
    before = len(renewed)
    _crossing(10.0, 47)
    assert len(renewed) > before + 10  # its failed Fatrop solves, each solver then made anew
    after = _crossing(5.0, 50)
    assert after == alone  # every field but the wall time, bit for bit
