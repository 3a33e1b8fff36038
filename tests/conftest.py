import os
import sys
import tempfile
from pathlib import Path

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
