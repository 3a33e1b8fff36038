"""Bad scenario files: each kind of bad input is one clear line naming the key, exit code 2,
and no output folder."""

import sys
from pathlib import Path

import pytest
from fixtures import USER_SCENARIO, edited

from formation.scenarios import load_scenario
from formation.scenarios.cli import main
from formation.scenarios.spec.load import loads_scenario

GOOD = USER_SCENARIO
PLANNED = edited("v = 1.0\nw = 0.1", "goal = [8.0, 0.0, 0.0]")
"""The user scenario with its leader planned to (8, 0)."""


BAD = [
    ("syntax", edited("dt = 0.02", "dt = = 0.02"), "", "line 3"),
    ("unknown top key", edited("dt = 0.02", "dt = 0.02\nspeed = 3"), "speed", "unknown key"),
    ("unknown robot key", edited("d = 0.1", "d = 0.1\nmass = 2"), "robot.mass", "unknown key"),
    (
        "unknown follower key",
        edited("psi = 2.5", "psi = 2.5\nphi = 1"),
        "followers[0].phi",
        "unknown key",
    ),
    (
        "psi on l-l",
        edited("l = [1.0, 1.0]", "l = [1.0, 1.0]\npsi = 1"),
        "followers[2].psi",
        "l-l",
    ),
    (
        "unknown leader",
        edited('leader = "A"\nl = 1.0\npsi = 2.5', 'leader = "Z"\nl = 1.0\npsi = 2.5'),
        "followers[0].leader",
        "unknown robot 'Z'",
    ),
    ("repeated name", edited('name = "C"', 'name = "B"'), "followers[1].name", "used twice"),
    (
        "leader name reused",
        edited('name = "B"', 'name = "A"'),
        "followers[0].name",
        "used twice",
    ),
    (
        "coinciding leaders",
        edited('leaders = ["B", "C"]', 'leaders = ["B", "B"]'),
        "followers[2].leaders",
        "coincide",
    ),
    (
        "cycle",
        edited('leader = "A"\nl = 1.0\npsi = 2.5', 'leader = "D"\nl = 1.0\npsi = 2.5'),
        "followers[2].leaders",
        "cycle",
    ),
    (
        "l <= d",
        edited("l = 1.0\npsi = 2.5", "l = 0.1\npsi = 2.5"),
        "followers[0].l",
        "greater than d",
    ),
    (
        "l-l l <= d",
        edited("l = [1.0, 1.0]", "l = [1.0, 0.05]"),
        "followers[2].l",
        "greater than d",
    ),
    ("zero dt", edited("dt = 0.02", "dt = 0.0"), "dt", "positive"),
    ("negative duration", edited("duration = 4.0", "duration = -4.0"), "duration", "positive"),
    ("not whole steps", edited("dt = 0.02", "dt = 0.03"), "duration", "whole number of steps"),
    (
        "short start",
        edited("start = [0.0, 0.0, 0.0]", "start = [0.0, 0.0]"),
        "leader.start",
        "3 numbers",
    ),
    ("short l-l l", edited("l = [1.0, 1.0]", "l = [1.0]"), "followers[2].l", "2 numbers"),
    ("string for number", edited("radius = 0.15", 'radius = "big"'), "robot.radius", "number"),
    ("bool for number", edited("radius = 0.15", "radius = true"), "robot.radius", "number"),
    ("negative radius", edited("radius = 0.15", "radius = -1.0"), "robot.radius", "positive"),
    ("missing d", edited("d = 0.1\n", ""), "robot.d", "missing"),
    (
        "C1 control in a name",
        edited('name = "B"', 'name = "x\\u009b31my"'),
        "followers[0].name",
        "printable",
    ),
    (
        "next line in a name",
        edited('name = "B"', 'name = "x\\u0085y"'),
        "followers[0].name",
        "printable",
    ),
    (
        "line separator",
        edited('name = "B"', 'name = "x\\u2028y"'),
        "followers[0].name",
        "printable",
    ),
    ("bidi override", edited('name = "B"', 'name = "x\\u202ey"'), "followers[0].name", "printable"),
    ("huge integer", edited("duration = 4.0", "duration = 1" + "0" * 400), "duration", "within"),
    ("denormal dt", edited("dt = 0.02", "dt = 5e-324"), "dt", "1e12 steps"),
    ("rate off the steps", edited("d = 0.1", "d = 0.1\nrate = 30.0"), "robot.rate", "whole"),
    ("rate too slow", edited("d = 0.1", "d = 0.1\nrate = 1e-300"), "robot.rate", "at most"),
    ("tick beyond the run", edited("d = 0.1", "d = 0.1\nrate = 0.1"), "robot.rate", "longer"),
    ("negative a_max", edited("d = 0.1", "d = 0.1\na_max = -2.0"), "robot.a_max", "positive"),
    ("missing robot", edited("[robot]\nd = 0.1\nradius = 0.15\n", ""), "robot", "missing"),
    (
        "unknown law",
        edited('law = "l-psi"', 'law = "pid"'),
        "followers[0].law",
        "l-psi, trail, l-l",
    ),
    (
        "l-l without start",
        edited("start = [-1.8, 0.0, 0.0]\n", ""),
        "followers[2].start",
        "required",
    ),
    (
        "two motions",
        edited("w = 0.1", "w = 0.1\nsegments = [[4.0, 1.0, 0.0]]"),
        "leader",
        "exactly one",
    ),
    ("no motion", edited("v = 1.0\nw = 0.1\n", ""), "leader", "exactly one"),
    (
        "short segments",
        edited("v = 1.0\nw = 0.1", "segments = [[1.0, 1.0, 0.0]]"),
        "leader.segments",
        "shorter than the duration",
    ),
    (
        "bad segment row",
        edited("v = 1.0\nw = 0.1", "segments = [[1.0, 1.0]]"),
        "leader.segments[0]",
        "3 numbers",
    ),
    (
        "negative segment",
        edited("v = 1.0\nw = 0.1", "segments = [[-1.0, 1.0, 0.0], [9.0, 1, 0]]"),
        "leader.segments[0]",
        "positive",
    ),
    (
        "unknown planner key",
        PLANNED + "\n[planner]\nsolver = 1\n",
        "planner.solver",
        "unknown key",
    ),
    (
        "bad cost",
        PLANNED + '\n[planner]\ncost = "fuel"\n',
        "planner.cost",
        "velocity or effort",
    ),
    (
        "zero intervals",
        PLANNED + "\n[planner]\nintervals = 0\n",
        "planner.intervals",
        "integer in [1, 2000]",
    ),
    (
        "free time without weight",
        PLANNED + "\n[planner]\nfree_time = true\n",
        "planner.time_weight",
        "positive",
    ),
    (
        "planned horizon beyond what Fatrop solves (it iterated for minutes, deaf to SIGTERM)",
        PLANNED.replace("duration = ", "duration = 1e6 #", 1).replace("dt = 0.02", "dt = 0.5"),
        "duration",
        "at most 10000 s",
    ),
    (
        "planned speed bound beyond any robot",
        PLANNED.replace("[robot]", "[robot]\nv_max = 1e5", 1),
        "robot.v_max",
        "within 1000",
    ),
    (
        "planner without goal",
        GOOD + "\n[planner]\nintervals = 10\n",
        "planner",
        "leader.goal",
    ),
    ("short goal", edited("v = 1.0\nw = 0.1", "goal = [8.0, 0.0]"), "leader.goal", "3 numbers"),
    (
        "switching clearance",
        GOOD + "\n[switching]\ndistance = 0.3\nclearance = 0.4\n",
        "switching.clearance",
        "must exceed distance + hysteresis",
    ),
    (
        "switching key",
        GOOD + "\n[switching]\ndistance = 0.3\nrange = 2\n",
        "switching.range",
        "unknown key",
    ),
    (
        "switching missing",
        GOOD + "\n[switching]\nhysteresis = 0.3\n",
        "switching.distance",
        "missing",
    ),
    (
        "change robot",
        GOOD + '\n[[changes]]\nrobot = "Q"\nat = 1.0\nover = 1.0\nl = 1.0\npsi = 2.0\n',
        "changes[0].robot",
        "no follower named 'Q'",
    ),
    (
        "change l <= d",
        GOOD + '\n[[changes]]\nrobot = "B"\nat = 1.0\nover = 1.0\nl = 0.05\npsi = 2.0\n',
        "changes[0].l",
        "greater than d",
    ),
    (
        "change psi on l-l",
        GOOD + '\n[[changes]]\nrobot = "D"\nat = 1.0\nover = 1.0\nl = [1.0, 1.0]\npsi = 2.0\n',
        "changes[0].psi",
        "not a shape variable",
    ),
    (
        "change late",
        GOOD + '\n[[changes]]\nrobot = "B"\nat = 9.0\nover = 1.0\nl = 1.0\npsi = 2.0\n',
        "changes[0].at",
        "must lie in",
    ),
    (
        "change zero over",
        GOOD + '\n[[changes]]\nrobot = "B"\nat = 1.0\nover = 0.0\nl = 1.0\npsi = 2.0\n',
        "changes[0].over",
        "positive",
    ),
    (
        "obstacle key",
        edited("radius = 0.4", "radius = 0.4\nheight = 1"),
        "obstacles[0].height",
        "unknown key",
    ),
    (
        "obstacles not tables",
        "obstacles = 3\n" + edited("[[obstacles]]\ncenter = [3.0, 3.0]\nradius = 0.4\n", ""),
        "obstacles",
        "array of tables",
    ),
    (
        "zero gain",
        edited("gains = [1.0, 3.0]", "gains = [0.0, 3.0]"),
        "followers[1].gains",
        "positive",
    ),
    ("negative noise", GOOD + "\n[sensing]\nnoise_l = -0.1\n", "sensing.noise_l", "negative"),
    ("fractional delay", GOOD + "\n[sensing]\ndelay = 1.5\n", "sensing.delay", "integer"),
    ("delay too long", GOOD + "\n[sensing]\ndelay = 100000\n", "sensing.delay", "fewer than"),
    ("zero window", GOOD + "\n[sensing]\nwindow = 0\n", "sensing.window", "at least 1"),
    ("sensing key", GOOD + "\n[sensing]\nbias = 1\n", "sensing.bias", "unknown key"),
    (
        "estimate not bool",
        GOOD + "\n[sensing]\nestimate_velocity = 1\n",
        "sensing.estimate_velocity",
        "true or false",
    ),
    ("stop speed", GOOD + "\n[safety]\nstop_speed = 0\n", "safety.stop_speed", "positive"),
    (
        "singular order",
        GOOD + "\n[safety]\nsingular_enter = 0.3\nsingular_exit = 0.2\n",
        "safety.singular_enter",
        "below singular_exit",
    ),
    (
        "singular exit",
        GOOD + "\n[safety]\nsingular_exit = 1.5\n",
        "safety.singular_exit",
        "below 1",
    ),
    ("negative dwell", GOOD + "\n[safety]\ndwell = -1\n", "safety.dwell", "negative"),
    # Degrees by mistake: the followers drove ahead of the leader (accepted silently before).
    ("psi in degrees", edited("psi = 2.5", "psi = 137.5"), "followers[0].psi", "mean 2.40?"),
    ("psi in -degrees", edited("psi = -2.5", "psi = -137.5"), "followers[1].psi", "mean -2.40?"),
    ("psi far out", edited("psi = 2.5", "psi = 1e6"), "followers[0].psi", "in radians"),
    # Held over a 50 Hz tick, a gain of 100 turns the error over each tick: the run ended far
    # off its shape with nothing said.
    (
        "gain the tick cannot hold",
        edited("d = 0.1", "d = 0.1\nrate = 50").replace("[1.0, 3.0]", "[100.0, 3.0]"),
        "followers[1].gains",
        "keep it below 100",
    ),
    # Just past π: radians, not degrees; the hint is the same bearing within [-π, π].
    ("psi past pi", edited("psi = 2.5", "psi = 3.4"), "followers[0].psi", "bearing is -2.88"),
    (
        "change psi in degrees",
        GOOD + '\n[[changes]]\nrobot = "B"\nat = 1.0\nover = 1.0\nl = 1.0\npsi = 180\n',
        "changes[0].psi",
        "mean 3.14?",
    ),
    # Two measurements 1e-300 s apart: accepted, and the leader hit the disc; as replan.
    (
        "prediction window below a step",
        PLANNED + "\n[prediction]\nwindow = 1e-300\n",
        "prediction.window",
        "at least a step, dt = 0.02 s",
    ),
]


@pytest.mark.parametrize(("text", "key", "words"), [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, text, key, words):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    code = main(["run", str(path), "--out", str(out), "--no-plots"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1, err
    line = err[0]
    assert line.startswith(f"formation: error: {path}: ")
    if key:
        assert f": {key}: " in line, line
    assert words in line, line
    assert "Traceback" not in line
    assert not out.exists()


def test_missing_file(tmp_path, capsys):
    code = main(["run", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "nope.toml: no such file" in err[0]


@pytest.mark.parametrize("flags", [[], ["--no-plots", "--mcap"], ["--no-plots", "--animate"]])
def test_drawing_too_many_robots_is_refused_before_any_work(tmp_path, capsys, flags):
    """A 2,500-robot star with figures, MCAP or an animation: still drawing after 600 s and
    2.9 GB before (at 20,000 robots); refused at once now."""
    head = 'name = "star"\nduration = 0.1\ndt = 0.01\n[robot]\nd = 0.1\nradius = 0.05\n'
    lines = [head + '[leader]\nname = "R0"\nstart = [0.0, 0.0, 0.0]\nv = 0.5']
    for i in range(1, 2500):
        law = f'law = "l-psi"\nleader = "R0"\nl = {1.0 + i * 1e-3}\npsi = 3.0'
        lines.append(f'[[followers]]\nname = "R{i}"\n{law}')
    path = tmp_path / "star.toml"
    path.write_text("\n".join(lines) + "\n")
    out = tmp_path / "o"
    assert main(["run", str(path), "--out", str(out), *flags]) == 2
    err = capsys.readouterr().err
    assert "more than the 2000" in err and "simulating" not in err and not out.exists()


def test_a_scenario_saved_with_a_byte_order_mark_loads(tmp_path):
    """Windows editors write one: a TOML syntax error at line 1 before."""
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + USER_SCENARIO.encode())
    assert load_scenario(path).name == "user"


def test_psi_written_as_pi_to_four_digits_loads():
    """Built-ins write ψ = 3.1416, a hair above π: a bearing, not degrees."""
    scenario = loads_scenario(edited("psi = 2.5", "psi = 3.1416"))
    assert scenario.formation.followers[0].law.desired[1] == 3.1416


@pytest.mark.parametrize("seeds", ["0", "-1", "many"])
def test_the_monte_carlo_refuses_a_count_of_seeds_below_one(seeds, capsys):
    """--seeds 0 or -1 was a traceback (an empty sweep); now argparse's one-line error."""
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    import replan_montecarlo

    with pytest.raises(SystemExit) as exit_:
        replan_montecarlo.main(["--seeds", seeds])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "argument --seeds" in err[-1] and "Traceback" not in "\n".join(err)
