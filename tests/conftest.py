import os
import sys
import tempfile
from pathlib import Path

from hypothesis import settings

sys.path.insert(0, str(Path(__file__).parent))

# Compiled rollouts go to a cache of this test session's own, not the user's.
os.environ["FORMATION_CACHE"] = tempfile.mkdtemp(prefix="formation-test-cache-")

# The same examples on every run and machine, and no replay of an earlier run's failures from
# a database: a property test either always passes or always fails. (Random search found the
# one flaky failure the suite had, a mutated scenario: tests/test_chaos.py keeps it as a case.)
settings.register_profile("deterministic", derandomize=True, database=None, deadline=None)
settings.load_profile("deterministic")
