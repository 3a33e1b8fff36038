"""A warm re-solve stops at a looser tolerance than a first plan (``WARM_TOLERANCE``), and
after it only the leader's clearance and the limits were checked: a follower's place, a
defect or the start could be off by up to the solver's tolerance. Where a row or bound is off
by more than ``ROW_TOL`` the re-solve is now solved on to the solver's own tolerance."""

import pytest
from test_receding import _warm_and_cold

from formation.control.model.obstacles import Disc
from formation.planner import solve

DISC = Disc((5.0, 0.3), 0.5, (0.0, 0.02))


def test_a_re_solve_off_by_more_than_row_tol_is_solved_on_to_the_exact_plan(monkeypatch):
    loose, cold = _warm_and_cold(DISC)  # its rows off by about 6e-7, within ROW_TOL: kept
    assert loose.cost != cold.cost and loose.cost == pytest.approx(cold.cost, rel=2e-5)
    monkeypatch.setattr(solve, "ROW_TOL", 1e-7)
    warm, cold = _warm_and_cold(DISC)
    assert warm.iterations > loose.iterations
    assert warm.cost == pytest.approx(cold.cost, rel=1e-12)
