"""README's *Measured* section, made from the results files the benchmarks write
(``benchmarks/results/*.json``): ``python docs/measured.py`` prints it, ``--write`` puts it in
README.md between its markers, and tests/test_docs_numbers.py fails when they differ.

To refresh the numbers, rerun the benchmarks on one machine, one after another::

    python benchmarks/rollout.py --out benchmarks/results/rollout.json
    python benchmarks/rollout.py --scale --out benchmarks/results/rollout_scale.json
    (cd benchmarks && python rollout_peers.py --out results/rollout_peers.json)
    python benchmarks/planner_speed.py --scenes --out benchmarks/results/planner_speed.json
    python benchmarks/animation.py --out benchmarks/results/animation.json
    formation compare --out /tmp/compare && cp /tmp/compare/compare.json benchmarks/results/
    python benchmarks/replan_montecarlo.py --out benchmarks/results/replan_montecarlo.json \
        --figure docs/figures/replan_montecarlo.png
    python benchmarks/replanning.py --out benchmarks/results/replanning.json
    python benchmarks/sweep.py --out benchmarks/results/sweep.json
    python benchmarks/sweep_example.py --out benchmarks/results/sweep_example.json
    python docs/sweep_example_table.py --write
    python benchmarks/crossing_turn_once.py --out benchmarks/results/crossing_turn_once.json
    python benchmarks/suite_time.py --out benchmarks/results/suite.json
    python docs/measured.py --write
    python docs/quoted.py --write

(Until ``suite.json`` is written the section says nothing of the suite's duration.)
"""

import argparse
import json
import textwrap
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
README = ROOT / "README.md"
BEGIN = "<!-- measured: written by docs/measured.py from benchmarks/results; do not edit -->"
END = "<!-- end of measured -->"


def _load(name: str) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((RESULTS / name).read_text())
    return data


def _times(x: float) -> str:
    return f"{x:.0f}×" if x >= 10 else f"{x:.1f}×"


def _series(values: list[str]) -> str:
    return ", ".join(values[:-1]) + " and " + values[-1] if len(values) > 1 else values[0]


SWEEP = "sweep.json"
"""``benchmarks/sweep.py``'s results: a 64-variant ``formation sweep`` against one run."""


def sweep_bullet(sweep: dict[str, Any]) -> str:
    return (
        f"a {sweep['variants']}-variant `formation sweep` of `lines_and_arcs` on "
        f"{sweep['workers']} local workers takes {sweep['sweep_over_run_wall']:.1f}× the wall "
        f"time of one `formation run` of it ({sweep['sweep_over_run_cpu']:.1f}× its CPU time, "
        f"{1e3 * sweep['extra_cpu_per_variant_s']:.0f} ms of CPU a variant beyond the run's), "
        f"against a target of {sweep['target_wall_ratio']:g}× the wall time, at a load "
        f"average of {sweep['load_average']:.1f} (`benchmarks/sweep.py`);"
    )


SUITE = "suite.json"
"""``benchmarks/suite_time.py``'s results: how long ``python -m pytest`` took."""


def suite_bullet(suite: dict[str, Any]) -> str:
    """The bullet of how long the test suite took, from ``suite.json``'s data."""
    tests = suite["tests"]
    return (
        f"the test suite (`{suite['command']}`, {tests.get('passed', 0):,} tests, every rollout "
        f"compiled anew) takes {suite['wall_s'] / 60:.1f} min, {suite['cpu_s'] / 60:.1f} min "
        f"of CPU, on {suite['cores']} cores at a load average of "
        f"{suite['load_average_start']:.1f} (`benchmarks/suite_time.py`);"
    )


PEERS = "rollout_peers.json"
"""``benchmarks/rollout_peers.py``'s results: the engine against NumPy and SoA C rollouts."""


LIBM = "libm_floor.json"
"""``benchmarks/libm_floor.py``'s results: the libm calls of the rollout alone against NumPy."""


def peers_bullet(peers: dict[str, Any], libm: dict[str, Any]) -> str:
    """The bullet of the engine against the rollouts a user would write, from their data and
    the libm calls' floor."""
    numpy, soa = peers["engine_over_numpy"], peers["engine_over_soa"]
    gap = max(max(r["max_relative_difference"].values()) for r in peers["rows"])
    agree = "bit for bit" if gap == 0 else f"to {gap:.0e} of the largest coordinate"
    memory = peers["memory"]
    return (
        "against the rollouts a user would write of the same laws (stars of l–ψ followers, RK4, "
        "every pose and command stored, the engine's safety filter off since they have none; "
        f"both agree with the engine {agree}), the engine takes "
        f"{_series([f'{v:.2f}×' for v in numpy.values()])} the CPU time of vectorised NumPy "
        f"at {peers['numpy_robots']:,} robots over {_series(list(numpy))} steps and "
        f"{_series([f'{v:.2f}×' for v in soa.values()])} that of a structure-of-arrays C loop "
        f"sharing each robot's cos/sin at {peers['soa_robots']:,} robots (that loop itself takes "
        f"{_series([f'{v:.2f}×' for v in peers['soa_over_numpy'].values()])} NumPy's time at "
        f"{peers['numpy_robots']:,} robots, and the libm calls alone, one sincos a robot and one "
        f"atan2 a follower at every RK4 stage, take {libm['libm_over_numpy']:.2f}× at "
        f"{libm['robots']:,} robots and {libm['steps']} steps, `benchmarks/libm_floor.py`: the "
        "floor of an engine that computes what CasADi's VM computes, bit for bit); its output "
        "takes "
        f"{memory['tracemalloc_peak_bytes_per_robot_sample']:.0f} B per robot-sample at its "
        f"peak, {memory['trajectory_bytes_per_robot_sample']:.0f} B kept in the trajectory "
        f"({memory['rss_growth_bytes'] / 1e9:.2f} GB of resident memory at "
        f"{memory['robots']:,} robots, {memory['steps']} steps; medians of "
        f"{peers['repeats']}, interleaved; `benchmarks/rollout_peers.py`);"
    )


def section() -> str:
    """The section's text, every number from a results file."""
    rollout, scale = _load("rollout.json"), _load("rollout_scale.json")
    planner, animation, compare = (
        _load("planner_speed.json"),
        _load("animation.json"),
        _load("compare.json"),
    )
    biggest = max(r["robots"] for r in scale["rows"])
    at_biggest = [r for r in scale["rows"] if r["robots"] == biggest]
    largest = max((r for r in at_biggest if not r["filter"]), key=lambda r: r["rollout_s"])
    filtered = max((r for r in at_biggest if r["filter"]), key=lambda r: r["rollout_s"])
    rows = compare["rows"]
    gap = max(rollout["max_difference_c_vs_vm"], rollout["max_difference_c_vs_hand_written"])
    agree = "bit for bit" if gap == 0 else f"to {gap:.0e} m"
    robots = _series([str(r["robots"]) for r in rows])
    solves = _series([_times(r["ratio"]) for r in rows])
    builds = _series([_times(r["ratio_with_builds"]) for r in rows])
    targets = animation["targets"]
    bullets = [
        f"the compiled engine rolls {rollout['robots']} robots out at "
        f"{rollout['generated_over_hand_written']:.2f}× the time of a hand-written C loop of the "
        f"same laws, and agrees with it and with CasADi's VM {agree}; "
        f"{largest['robots']:,} robots run {largest['steps']} steps in "
        f"{largest['rollout_s']:.1f} s of CPU, {filtered['steps']} steps in "
        f"{filtered['rollout_s']:.1f} s with every robot's safety filter on "
        "(`benchmarks/rollout.py [--scale]`);",
        f"the planner's cold solve takes {planner['cold_over_rockit']:.2f}× the CPU time of "
        f"rockit's DirectCollocation and {planner['cold_over_rockit_shooting']:.2f}× that of its "
        "MultipleShooting (both with `expand=True`, their costs agreeing) and "
        f"{planner['cold_over_textbook']:.2f}× that of the textbook CasADi Opti formulation of "
        f"the same problem, its warm re-solve {planner['warm_over_textbook_warm']:.2f}× the "
        "warm-started textbook's (both stopping at the re-solve tolerance, 1e-4), exact "
        "clearance included; `crossing_turn`'s re-solves take "
        f"{1e3 * planner['crossing_turn_replan_median_s']:.1f} ms at the median (wall clock) and "
        f"`corridor_bend`'s plan {planner['corridor_bend_s']:.1f} s "
        "(`benchmarks/planner_speed.py --scenes`); the collocation's convergence orders are "
        "asserted by `tests/test_planner.py`;",
        f"the animation of the default scenario renders as a GIF in "
        f"{animation['gif_cpu_seconds']:.1f} s of CPU with a {animation['peak_mb']:.0f} MB peak, "
        f"against targets of {targets['seconds']:g} s and {targets['peak_mb']:g} MB, and as an "
        f"MP4 (ffmpeg) in {animation['mp4_over_gif_cpu']:.2f}× the GIF's CPU time, against a "
        f"target of {targets['mp4_over_gif']:g}× (`benchmarks/animation.py`);",
        "planning all robots centrally against planning the leader (on the same "
        f"{rows[0]['intervals']}-interval mesh) and letting feedback hold the formation: the "
        f"solves take {solves} as long at {robots} robots, and {builds} counting each side's "
        "one-off builds (`formation compare`, `benchmarks/results/compare.json`):",
    ]
    bullets.insert(1, peers_bullet(_load(PEERS), _load(LIBM)))
    bullets.insert(2, sweep_bullet(_load(SWEEP)))
    if (RESULTS / SUITE).exists():
        bullets.insert(0, suite_bullet(_load(SUITE)))
    lines = [
        BEGIN,
        "Ratios measured in one run on a 2-core machine, each by a script in `benchmarks/` that",
        "writes its numbers to `benchmarks/results/` (this section is made from those files):",
        "",
        *(textwrap.fill(b, 96, initial_indent="- ", subsequent_indent="  ") for b in bullets),
        END,
    ]
    return "\n".join(lines)


PLANNER = ROOT / "docs" / "planner.md"
TABLE_BEGIN = "<!-- compare table: written by docs/measured.py from compare.json; do not edit -->"
TABLE_END = "<!-- end of compare table -->"


def _s(x: float) -> str:
    return f"{x:.3f} s" if x < 1 else f"{x:.2f} s"


def compare_table() -> str:
    """docs/planner.md's table of ``formation compare``, from compare.json."""
    head = (
        "| robots | centralized solve | its build | min gap | final shape error | feedback "
        "(plan + rollout) | its build | min gap | final shape error | ratio | with builds |"
    )
    lines = [TABLE_BEGIN, head, "| " + " | ".join(["---"] * 11) + " |"]
    for r in _load("compare.json")["rows"]:
        cells = [
            str(r["robots"]),
            _s(r["centralized_s"]),
            _s(r["centralized_build_s"]),
            f"{r['centralized_min_gap_m']:.3f} m",
            f"{r['centralized_final_shape_error']:.1e}",
            _s(r["feedback_s"]),
            _s(r["feedback_build_s"]),
            f"{r['feedback_min_gap_m']:.3f} m",
            f"{r['feedback_final_shape_error']:.1e}",
            _times(r["ratio"]),
            _times(r["ratio_with_builds"]),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join([*lines, TABLE_END])


REPLAN_BEGIN = "<!-- replanning table: by docs/measured.py from replan_montecarlo.json -->"
REPLAN_END = "<!-- end of replanning table -->"


def replan_table() -> str:
    """docs/planner.md's table of ``benchmarks/replan_montecarlo.py``."""
    data = _load("replan_montecarlo.json")
    head = (
        "| leader | runs | failed | runs with a contact | least robot–disc gap: median | "
        "5th percentile | least | least robot–robot gap | leader's cost as driven, median | "
        "CPU a run, median |"
    )
    lines = [REPLAN_BEGIN, head, "| " + " | ".join(["---"] * 10) + " |"]
    for r in data["rows"]:
        setting = "planned once" if r["replan_hz"] == 0 else f"replans at {r['setting']}"
        cells = [
            setting,
            str(r["runs"]),
            str(r["failed"]),
            f"{100 * r['contact_rate']:.1f} %",
            f"{r['gap_median_m']:.3f} m",
            f"{r['gap_p5_m']:.3f} m",
            f"{r['gap_min_m']:.3f} m",
            f"{r['robot_gap_min_m']:.3f} m",
            f"{r['cost_median']:.3f}",
            _s(r["cpu_s_median"]),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join([*lines, REPLAN_END])


def between(text: str, begin: str, end: str) -> str:
    """The part of ``text`` from ``begin`` to ``end`` (markers included)."""
    return text[text.index(begin) : text.index(end) + len(end)]


def readme_section(text: str) -> str:
    """The section as README ``text`` holds it (markers included)."""
    return between(text, BEGIN, END)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--write", action="store_true", help="put it in README.md")
    args = parser.parse_args()
    made = section()
    table, replanning = compare_table(), replan_table()
    if args.write:
        text = README.read_text()
        README.write_text(text.replace(readme_section(text), made))
        text = PLANNER.read_text()
        text = text.replace(between(text, TABLE_BEGIN, TABLE_END), table)
        PLANNER.write_text(text.replace(between(text, REPLAN_BEGIN, REPLAN_END), replanning))
    print(made)
    print(table)
    print(replanning)


if __name__ == "__main__":
    main()
