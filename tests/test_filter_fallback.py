"""The safety filter where no command of its box meets every constraint, without limits: it
takes the box's command of greatest least slack, as it does within limits. Braking to rest
there instead let a disc walk into a pinched robot, made the command jump at the box's edge
and a crowd flip between changing and braking; and the float export never closed the box."""

import shutil
import subprocess

import numpy as np
import pytest
from test_filter_unlimited import RADIUS, _file, _filter, _params, _pinched
from test_filter_unlimited import _shared as _unlimited

from formation.control.laws.barrier import NEIGHBOUR, NEIGHBOURS, Neighbour, Status
from formation.scenarios import loads_scenario, run
from formation.scenarios.cli.command import main

CC = shutil.which("cc")


@pytest.mark.parametrize("side", [1.0, -1.0], ids=["left", "right"])
def test_a_pinched_robot_gets_away_from_a_disc_walking_at_it(side):
    """The pinched file of three without limits, a disc of 0.1 m walking at the middle robot
    from its side at 0.3 m/s: braking to rest where its box held no safe command, the robot
    stood until the disc walked into it (10 cm deep); taking the most slack, it gets away."""
    disc = (
        f"[[obstacles]]\ncenter = [0.05, {0.8 * side!r}]\nradius = 0.1\n"
        f"velocity = [0.0, {-0.3 * side!r}]\n"
    )
    text = _file(0.1).replace("duration = 0.5", "duration = 4.0") + disc
    summary = run(loads_scenario(text)).summary
    assert summary.diverged is None
    assert summary.collisions == 0
    assert summary.min_clearance.robot_obstacle > 0.03


def test_the_command_is_continuous_where_the_program_becomes_infeasible():
    """The pinched robot's tilt swept through where its QP's command leaves the box: braking,
    the command jumped from the QP's (a turn of 2.28 rad/s) to [0, 0] within one ulp of tilt;
    the command of most slack is the QP's where the feasible set shrinks to a point."""
    commands = []
    statuses = set()
    for tilt in np.linspace(0.3, 0.4, 201):
        command, status = _filter(_pinched(float(tilt), 0.01), [0.3, 0.0], _unlimited())
        commands.append(command)
        statuses.add(status)
    assert statuses == {Status.CHANGED, Status.BRAKING}
    steps = np.abs(np.diff(np.array(commands), axis=0))
    assert np.max(steps) < 0.02
    edge = [_filter(_pinched(t, 0.01), [0.3, 0.0], _unlimited()) for t in (0.3584494, 0.3584495)]
    assert np.max(np.abs(np.subtract(edge[0][0], edge[1][0]))) < 1e-5


PROGRAM = r"""
#include <stdio.h>
#include "formation_controller.c"

int main(void) {
  static const casadi_real others[2 * FORMATION_OTHER] = {%(others)s};
  static const casadi_real params[FORMATION_FILTER_PARAMS] = {%(params)s};
  casadi_real shared[FORMATION_SHARED] = {0}, pose[3] = {0, 0, 0}, nominal[2] = {0.3, 0};
  casadi_real command[2], status;
  formation_scratch wk;
  formation_surroundings s = {0};
  shared[FORMATION_SHARED_V_MAX] = FORMATION_NO_LIMIT;
  shared[FORMATION_SHARED_V_MIN] = -FORMATION_NO_LIMIT;
  shared[FORMATION_SHARED_W_MAX] = FORMATION_NO_LIMIT;
  shared[FORMATION_SHARED_A_MAX] = FORMATION_NO_LIMIT;
  shared[FORMATION_SHARED_ALPHA_MAX] = FORMATION_NO_LIMIT;
  shared[FORMATION_SHARED_RADIUS] = %(radius)r;
  s.params = params; s.pose = pose; s.others = others; s.other_count = 2;
  if (formation_filter_command(&wk, shared, &s, nominal, nominal, 0.01, command, &status))
    return 1;
  printf("%%.9g %%.9g %%d\n", (double)command[0], (double)command[1], (int)status);
  return 0;
}
"""


@pytest.mark.skipif(CC is None, reason="needs a C compiler")
@pytest.mark.parametrize("precision", [[], ["--float"]], ids=["double", "float"])
def test_the_exported_filter_closes_its_box_in_both_builds(tmp_path, precision):
    """The pinched robot (tilt 0.05 rad) in the exported controller without limits: the float
    build's NO_LIMIT is inf, and an open side tested as ``lo < -NO_LIMIT / 2`` (-inf < -inf)
    never closed, so it turned at the QP's -16 rad/s where the simulation's stays within its
    box. Both builds give the simulation's command."""
    rows = _pinched(0.05, 0.01).reshape(NEIGHBOURS, NEIGHBOUR)[:2, : Neighbour.USED]
    values = {
        "others": ", ".join(repr(float(x)) for x in rows.ravel()),
        "params": ", ".join(repr(float(x)) for x in _params()),
        "radius": RADIUS,
    }
    folder = tmp_path / "c"
    assert main(["codegen", "--out", str(folder), *precision]) == 0
    (folder / "pinch.c").write_text(PROGRAM % values)
    build = [CC, "-std=c99", "-O1", "-o", "pinch", "pinch.c", "-lm"]
    subprocess.run(build, cwd=folder, check=True)
    ran = subprocess.run([str(folder / "pinch")], capture_output=True, text=True, check=True)
    v, w, status = ran.stdout.split()
    expected, expected_status = _filter(_pinched(0.05, 0.01), [0.3, 0.0], _unlimited())
    assert int(status) == expected_status == Status.BRAKING
    assert abs(float(v) - expected[0]) < 1e-4
    assert abs(float(w) - expected[1]) < 1e-4 * (1 + abs(expected[1]))
    assert abs(float(w)) < 3.0
