"""The stop hold of a trail follower holds it where its law put it: at its place in the
trail frame, not at the distance l from its leader's axle."""

import math

import numpy as np
import pytest

from formation.control import Disc, Follower, Formation, SegmentMotion, Simulator, TrailLaw
from formation.control.engine.settings import LoopSettings
from formation.control.laws.safety import Safety
from formation.control.laws.switching import Switching
from formation.control.model.modes import Mode

D = 0.2
V_MIN = -0.2


FAR = Disc((30.0, 30.0), 0.2)
"""An obstacle no follower comes near: the switching configuration, in its own law."""


@pytest.mark.parametrize(
    "turn_rate, switching",
    [(1.0, None), (2.0, None), (2.0, Switching(0.3, 0.2))],
    ids=["wide", "tight", "tight-switching"],
)
def test_a_trail_follower_at_its_place_stays_there_while_its_leader_stands(turn_rate, switching):
    """The leader makes a U-turn and stops; the trail law has brought its follower to rest at
    its place before the hold starts. The hold measured the castor's distance to the leader's
    axle (l-psi's l, not the trail frame's): on the 0.25 m U-turn it reversed at V_MIN and drove
    the follower 0.42 m off its place, with the leader standing still."""
    motion = SegmentMotion(((3.0, 0.5, 0.0), (math.pi / turn_rate, 0.5, turn_rate), (6.0, 0, 0)))
    formation = Formation(
        "L", (Follower("F", TrailLaw("L", 0.8, math.pi), (1.5, 1.5)),), D, v_min=V_MIN
    )
    obstacles = (FAR,) if switching else ()
    settings = LoopSettings(obstacles, switching, Safety(stop_speed=0.02, dwell=0.5))
    out = Simulator(formation, settings).run(motion, [[0, 0, 0], [-1.0, 0, 0]], 0.01, 1400)
    held = np.flatnonzero(out.mode[:, 1] == Mode.HOLD)
    assert held.size > 400
    v = out.control[:, 1, 0]
    assert abs(v[held[0] - 1]) < 1e-6  # at rest at its place as the hold starts
    assert np.abs(v[held]).max() < 1e-6
    moved = np.hypot(*(out.pose[held[-1], 1, :2] - out.pose[held[0], 1, :2]))
    assert moved < 1e-6
