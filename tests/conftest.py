import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import settings

sys.path.insert(0, str(Path(__file__).parent))

# Compiled rollouts go to a cache of the tests' own, never the user's: the pytest cache (see
# pytest_configure), or a temporary one without it.
os.environ["FORMATION_CACHE"] = tempfile.mkdtemp(prefix="formation-test-cache-")

# The same examples on every run and machine, and no replay of an earlier run's failures from
# a database: a property test either always passes or always fails. (Random search found the
# one flaky failure the suite had, a mutated scenario: tests/test_chaos.py keeps it as a case.)
settings.register_profile("deterministic", derandomize=True, database=None, deadline=None)
settings.load_profile("deterministic")


def pytest_configure(config: object) -> None:
    """Compiled rollouts persist between test sessions in the pytest cache (one folder per
    content hash, so a change of code builds anew); tests of the cache use their own."""
    cache = getattr(config, "cache", None)
    if cache is not None:
        folder = cache.mkdir("formation-compile")
        folder.chmod(0o700)  # a cache others can write is not used (see compiler.trusted)
        os.environ["FORMATION_CACHE"] = str(folder)


@pytest.fixture(autouse=True, scope="session")
def _leader_plans_shared() -> Iterator[None]:
    """Each leader planning problem is solved once per test process: the many runs of an
    unchanged built-in (corridor_bend's plan takes about 25 s) share its plan, and the progress
    lines it printed are said again. Replanning leaders and verbose solves are not shared."""
    from formation.scenarios.jobs import pipeline

    solved: dict[object, tuple[object, list[str]]] = {}
    original = pipeline.plan_leader

    def shared(scenario, *, progress=None, verbose=False):  # type: ignore[no-untyped-def]
        if scenario.planning is None or scenario.replanning is not None or verbose:
            return original(scenario, progress=progress, verbose=verbose)
        if scenario.planning not in solved:
            said: list[str] = []
            outcome = original(scenario, progress=said.append)
            solved[scenario.planning] = (outcome, said)
        outcome, said = solved[scenario.planning]
        for line in said:
            (progress or (lambda _: None))(line)
        return outcome

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(pipeline, "plan_leader", shared)
        yield
