"""The safety filter in the exported step API: off unless its numbers turn it on; on, a robot
it senses changes the command and one far away changes nothing; bad neighbours and bad
numbers are refused with the state untouched."""

import subprocess

import pytest

from formation.scenarios.cli.command import main

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]

PROGRAM = r"""
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "formation_controller.h"

static void follower(formation_follower* f, int on) {
  memset(f, 0, sizeof *f);
  f->config = FORMATION_CONFIG_L_PSI;
  f->gains[0] = 0.15; f->gains[1] = 2.0; f->gains[2] = 2.0;
  f->shared[FORMATION_SHARED_V_MAX] = 0.6;
  f->shared[FORMATION_SHARED_W_MAX] = 1.5;
  f->shared[FORMATION_SHARED_V_MIN] = -0.6;
  f->shared[FORMATION_SHARED_A_MAX] = 2.0;
  f->shared[FORMATION_SHARED_ALPHA_MAX] = 8.0;
  f->shared[FORMATION_SHARED_RADIUS] = 0.15;
  f->tick = 0.02;
  if (on) {
    f->filter[FORMATION_FILTER_ENABLED] = 1;
    f->filter[FORMATION_FILTER_MARGIN] = 0.05;
    f->filter[FORMATION_FILTER_GAIN] = 4.0;
    f->filter[FORMATION_FILTER_PROJECTION] = 0.05;
    f->filter[FORMATION_FILTER_RANGE] = FORMATION_NO_LIMIT;
    f->filter[FORMATION_FILTER_TURN] = 0.3;
  }
}

/* Behind a leader 1.2 m ahead driving at 0.6 m/s: the law drives forward at full speed. */
static void measure(formation_measurement* m, const casadi_real* others, int count) {
  memset(m, 0, sizeof *m);
  m->leader_pose[0][0] = 1.2;
  m->leader_velocity[0][0] = 0.6;
  m->desired[0] = 0.5;
  m->desired[1] = 3.141592653589793;
  m->neighbours = others;
  m->neighbour_count = count;
}

static int step(const formation_follower* f, const formation_measurement* m, casadi_real* c,
                formation_state* out) {
  formation_state s;
  int status = formation_controller_init(f, 0.5, &s);
  if (status != FORMATION_OK) return status;
  status = formation_controller_step(f, &s, m, c);
  if (out) *out = s;
  return status;
}

int main(void) {
  formation_follower on, off, bad;
  formation_measurement m;
  formation_state s, before;
  casadi_real law[2], far_c[2], near_c[2], c[2] = {7, 7};
  casadi_real blocker[FORMATION_OTHER] = {0.45, 0.0, 3.141592653589793, 0.0, 0.0};
  casadi_real far[FORMATION_OTHER] = {0.0, 30.0, 0.0, 0.0, 0.0};
  casadi_real broken[FORMATION_OTHER] = {0.45, NAN, 0.0, 0.0, 0.0};
  int refused = 0;
  follower(&on, 1);
  follower(&off, 0);
  measure(&m, blocker, 1);
  if (step(&off, &m, law, NULL) != FORMATION_OK) return 1;
  measure(&m, far, 1);
  if (step(&on, &m, far_c, NULL) != FORMATION_OK) return 1;
  measure(&m, blocker, 1);
  if (step(&on, &m, near_c, NULL) != FORMATION_OK) return 1;
  printf("law_v %.17g far_equal %d slowed %d\n", law[0],
         memcmp(law, far_c, sizeof law) == 0, near_c[0] < law[0] - 0.1);
  formation_controller_init(&on, 0.5, &s);
  before = s;
  measure(&m, broken, 1);
  refused += formation_controller_step(&on, &s, &m, c) == FORMATION_ERROR_MEASUREMENT;
  measure(&m, blocker, -1);
  refused += formation_controller_step(&on, &s, &m, c) == FORMATION_ERROR_NEIGHBOURS;
  measure(&m, NULL, 1);
  refused += formation_controller_step(&on, &s, &m, c) == FORMATION_ERROR_NEIGHBOURS;
  measure(&m, blocker, 1);
  bad = on;
  bad.filter[FORMATION_FILTER_GAIN] = 0;
  refused += formation_controller_step(&bad, &s, &m, c) == FORMATION_ERROR_PARAMETER;
  bad = on;
  bad.filter[FORMATION_FILTER_ENABLED] = 2;
  refused += formation_controller_step(&bad, &s, &m, c) == FORMATION_ERROR_PARAMETER;
  bad = on;
  bad.filter[FORMATION_FILTER_MARGIN] = NAN;
  refused += formation_controller_step(&bad, &s, &m, c) == FORMATION_ERROR_PARAMETER;
  printf("refused %d untouched %d\n", refused,
         memcmp(&s, &before, sizeof s) == 0 && c[0] == 7 && c[1] == 7);
  return 0;
}
"""


@pytest.mark.parametrize("precision", [[], ["--float"]], ids=["double", "float"])
def test_the_exported_controller_filters_and_refuses_what_it_should(tmp_path, precision):
    folder = tmp_path / "c"
    assert main(["codegen", "--out", str(folder), *precision]) == 0
    (folder / "filter.c").write_text(PROGRAM)
    subprocess.run(
        ["cc", *STRICT, "-o", "filter", "filter.c", "formation_controller.c", "-lm"],
        cwd=folder,
        check=True,
    )
    ran = subprocess.run([str(folder / "filter")], capture_output=True, text=True, timeout=60)
    assert ran.returncode == 0, ran.stdout + ran.stderr
    words = ran.stdout.split()
    said = {words[k]: float(words[k + 1]) for k in range(0, len(words), 2)}
    assert said["law_v"] > 0.5  # the law alone drives on at full speed
    assert said["far_equal"] == 1  # a robot far away: the law's command, bit for bit
    assert said["slowed"] == 1  # a robot just ahead: the filter holds it back
    assert said["refused"] == 6 and said["untouched"] == 1
