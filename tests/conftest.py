import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

# Compiled rollouts go to a cache of this test session's own, not the user's.
os.environ["FORMATION_CACHE"] = tempfile.mkdtemp(prefix="formation-test-cache-")
