"""The exported safety filter without limits closes its own box in the float build too, where
an absent limit is inf (it never did: an open side was tested as ``lo < -NO_LIMIT / 2``)."""

import shutil
import subprocess

import pytest
from test_filter_unlimited import RADIUS, _filter, _params, _pinched
from test_filter_unlimited import _shared as _unlimited

from formation.control.laws.barrier import NEIGHBOUR, NEIGHBOURS, Neighbour, Status
from formation.scenarios.cli.command import main

CC = shutil.which("cc")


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
