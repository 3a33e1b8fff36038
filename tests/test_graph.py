"""Formation graph validation."""

import pytest

from formation.control import Follower, Formation, LLaw, LPsiLaw
from formation.control.model.graph import FormationError


def _formation(*followers, leader="R1", d=0.1):
    return Formation(leader, tuple(followers), d)


def test_graph_edges_carry_law_and_shape():
    fm = _formation(
        Follower("R2", LPsiLaw("R1", 1.0, 2.0)),
        Follower("R3", LPsiLaw("R1", 1.0, -2.0)),
        Follower("R4", LLaw(("R2", "R3"), (1.0, 1.1))),
    )
    assert fm.graph.edges["R2", "R4"] == {"law": "l-l", "desired": (1.0, 1.1)}
    assert fm.graph.edges["R1", "R2"]["law"] == "l-psi"
    assert fm.graph.in_degree("R1") == 0


@pytest.mark.parametrize(
    ("followers", "robot", "key", "words"),
    [
        ((Follower("R2", LPsiLaw("R9", 1.0, 2.0)),), "R2", "leaders", "unknown robot 'R9'"),
        ((Follower("R1", LPsiLaw("R1", 1.0, 2.0)),), "R1", "name", "used twice"),
        (
            (Follower("R2", LPsiLaw("R1", 1, 2)), Follower("R2", LPsiLaw("R1", 1, -2))),
            "R2",
            "name",
            "used twice",
        ),
        ((Follower("R2", LLaw(("R1", "R1"), (1.0, 1.0))),), "R2", "leaders", "coincide"),
        ((Follower("R2", LPsiLaw("R2", 1.0, 2.0)),), "R2", "leaders", "itself"),
        (
            (Follower("R2", LPsiLaw("R3", 1.0, 2.0)), Follower("R3", LPsiLaw("R2", 1.0, 2.0))),
            None,
            "leaders",
            "cycle",
        ),
        ((Follower("R2", LPsiLaw("R1", 0.05, 2.0)),), "R2", "l", "greater than d"),
        ((Follower("R2", LLaw(("R1", "R3"), (1.0, 0.1))),), "R2", "l", "greater than d"),
        ((Follower("R2", LPsiLaw("R1", 1.0, 2.0), (0.0, 1.0)),), "R2", "gains", "positive"),
    ],
)
def test_invalid_formations_are_rejected(followers, robot, key, words):
    with pytest.raises(FormationError) as caught:
        _formation(*followers)
    if robot is not None:
        assert caught.value.follower == robot
    assert caught.value.key == key
    assert words in str(caught.value)


def test_cycle_names_its_path():
    with pytest.raises(FormationError, match=r"cycle: R\d -> R\d -> R\d"):
        _formation(Follower("R2", LPsiLaw("R3", 1.0, 2.0)), Follower("R3", LPsiLaw("R2", 1.0, 2.0)))
