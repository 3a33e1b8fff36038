"""The ``formation`` command: parses arguments and calls the library."""

import argparse
import contextlib
import json
import os
import sys
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict
from pathlib import Path

from formation.control.engine.compiler import CompilerConfigError
from formation.interrupts import raise_if_interrupted
from formation.scenarios.cli.arguments import MAX_SEEDS, Exit, parser
from formation.scenarios.jobs.pipeline import RunResult, plan_leader, run
from formation.scenarios.report.findings import LIMIT_TOLERANCE, over_limits
from formation.scenarios.report.folders import Command, check_target, write_folder, write_json
from formation.scenarios.report.output import write_plan, write_run
from formation.scenarios.spec.errors import ScenarioError
from formation.scenarios.spec.limits import check_drawable
from formation.scenarios.spec.load import (
    DEFAULT_SCENARIO,
    builtin_names,
    builtin_summary,
    load_scenario,
    parse_toml,
    read_scenario_text,
)


@contextlib.contextmanager
def _bar(what: str) -> Iterator[Callable[[int, int], None]]:
    """A progress bar on stderr, ``show(done, total)``: on a terminal redrawn when it grows,
    ended with a newline when done, or when the block ends early (an interrupt's message then
    starts a line of its own); into a log, a line at each tenth, never a carriage return."""
    shown, open_line = -1, False
    live = sys.stderr.isatty()
    width = 30 if live else 10

    def show(done: int, total: int) -> None:
        nonlocal shown, open_line
        raise_if_interrupted()
        filled = done * width // max(total, 1)
        if filled == shown and done < total:
            return
        shown = filled
        bar = "#" * (filled * 30 // width) + "." * (30 - filled * 30 // width)
        line = f"formation: {what} [{bar}] {done}/{total}"
        if not live:
            print(line, file=sys.stderr, flush=True)
            return
        end = "\n" if done >= total else ""
        open_line = done < total
        print("\r" + line, end=end, file=sys.stderr, flush=True)

    try:
        yield show
    finally:
        if open_line:
            print(file=sys.stderr, flush=True)


def _sweep(args: argparse.Namespace) -> int:
    from formation.scenarios.sweep import (
        by_setting,
        dropped_keys,
        execute,
        parse_axis,
        plan_sweep,
        sweep_figure,
        table_lines,
        write_csv,
    )

    text, source = read_scenario_text(args.scenario)
    axes = [parse_axis(a) for a in args.axes]
    if not 1 <= args.seeds <= MAX_SEEDS:
        raise ScenarioError("--seeds", "", f"must lie in [1, {MAX_SEEDS}] (got {args.seeds})")
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise ScenarioError("--workers", "", f"must lie in [1, 256] (got {args.workers})")
    base = parse_toml(text, source)
    sweep = plan_sweep(base, source, axes, args.seeds)
    for axis in axes:
        if dropped := dropped_keys(base, axis):
            _progress(
                f"warning: --set {axis.key}={{...}} replaces the whole table, so "
                f"{', '.join(dropped)} take their defaults (--set {axis.key}.KEY=V sets one)"
            )
    out = args.out or Path("runs") / f"{sweep.name}-sweep"
    check_target(out, Command.SWEEP, args.force, scenario=sweep.name)
    if args.seeds > 1 and not sweep.noisy:
        _progress("warning: no [sensing] noise is set, so every seed gives the same rollout")
    where = args.scheduler or "local processes"
    count = len(sweep.variants)
    _progress(f"{count} rollout{'s' if count > 1 else ''} on {where}")
    with _bar("sweeping") as show:
        outcomes = execute(sweep, args.scheduler, args.workers, show)

    def write(folder: Path) -> None:
        write_csv(folder / "sweep.csv", sweep, outcomes)
        if not args.no_plots:
            sweep_figure(sweep, outcomes, folder / "sweep.png")

    write_folder(out, write, Command.SWEEP, force=args.force, scenario=sweep.name)
    print("\n".join(table_lines(by_setting(sweep, outcomes))))
    print(f"-> {printed(out)}")
    return Exit.OK


def _progress(message: str) -> None:
    raise_if_interrupted()
    print(f"formation: {message}", file=sys.stderr, flush=True)


def _run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    out = args.out or Path("runs") / scenario.name
    check_target(out, Command.RUN, args.force, scenario=scenario.name)
    robots = len(scenario.formation.names)
    for wanted, what in (
        (not args.no_plots, "figures"),
        (args.animate, "animation"),
        (args.mcap, "MCAP"),
    ):
        if wanted:
            check_drawable(scenario.source, robots, what)
    result = run(scenario, progress=_progress, verbose=args.verbose)

    def figures(run_result: RunResult, folder: Path) -> None:
        if not args.no_plots:
            from formation.scenarios.plots.figures import write_figures

            _progress("drawing figures")
            write_figures(run_result, folder)
        if args.mcap:
            from formation.scenarios.report.foxglove import write_mcap

            _progress("writing run.mcap")
            write_mcap(run_result, folder / "run.mcap")
        if args.animate:
            from formation.scenarios.plots.animation import animate

            with _bar("animating") as bar:
                path = animate(run_result, folder, lambda frame, total: bar(frame + 1, total))
            _progress(f"wrote {path.name}")

    write_run(result, out, figures, force=args.force)
    summary = result.summary
    for shape in summary.unreachable:
        _progress(
            f"warning: {shape.robot}'s l-l shape (l1, l2) = ({shape.l1:g}, {shape.l2:g}) m cannot "
            f"be met: its leaders settle {shape.span:.3g} m apart, and a triangle needs "
            "|l1 - l2| <= that <= l1 + l2"
        )
    for beyond in over_limits(summary.motion, summary.limits):
        _progress(f"warning: {beyond} (by more than {LIMIT_TOLERANCE:g} of it)")
    for event in summary.singularities:
        _progress(
            f"warning: {event.robot} near the l-l singular configuration at t = {event.t:g} s "
            f"(sin(gamma1 - gamma2) = {event.sin_gap:.2e})"
        )
    if args.json:
        print(json.dumps(summary.to_dict(), indent=2))
    else:
        clear = summary.min_clearance
        print(
            f"{scenario.name}: {len(summary.robots)} robots, {summary.simulate.steps} steps in "
            f"{summary.simulate.wall_time_s:.3f} s; final shape error "
            f"{summary.final_shape_error:.2e}; min clearance robot-robot "
            f"{_metres(clear.robot_robot)}, robot-obstacle {_metres(clear.robot_obstacle)}; "
            f"{summary.collisions} collisions -> {printed(out)}"
        )
        if summary.safety_filter is not None:
            print(summary.safety_filter.line())
    if summary.diverged is not None:
        where = summary.diverged
        print(
            f"formation: diverged: {where.robot} left the sane bounds at t = {where.t:g} s "
            f"({where.reason}); results up to then -> {printed(out)}",
            file=sys.stderr,
        )
        return Exit.DIVERGED
    return Exit.OK


def printed(path: Path) -> str:
    """``path`` as a summary line shows it: quoted and escaped if it holds a character that a
    terminal acts on (a newline would split the line)."""
    text = str(path)
    return text if text.isprintable() else repr(text)


def _metres(value: float | None) -> str:
    return "none" if value is None else f"{value:.3f} m"


def _plan(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    out = args.out or Path("runs") / f"{scenario.name}-plan"
    check_target(out, Command.PLAN, args.force, scenario=scenario.name)
    outcome = plan_leader(scenario, progress=_progress, verbose=args.verbose)
    write_plan(outcome, scenario, out, force=args.force)
    summary = outcome.summary
    if args.json:
        print(json.dumps({"scenario": scenario.name, "plan": asdict(summary)}, indent=2))
    else:
        print(
            f"{scenario.name}: plan {summary.status} ({summary.solver}), cost {summary.cost:.6g}, "
            f"{summary.duration:g} s, {summary.iterations} iterations in "
            f"{summary.solve_time_s:.3f} s -> {printed(out)}"
        )
    return Exit.OK


def _codegen(args: argparse.Namespace) -> int:
    from formation.control.engine.embed import BUILT, Real, generate_laws
    from formation.control.engine.export import missing_configs
    from formation.control.engine.replay import write_replay
    from formation.control.laws.follower import configs
    from formation.scenarios.jobs.replay import scenario_recording

    real: Real = "float" if args.float else "double"
    chosen = configs() if args.configs is None else args.configs
    recording, name = None, None
    if args.scenario is not None:
        scenario = load_scenario(args.scenario)
        name = scenario.name
        check_target(args.out, Command.CODEGEN, args.force, built=BUILT, scenario=name)
        _progress(f"rolling out {scenario.name} to record its control ticks")
        recording = scenario_recording(scenario)
        missing = missing_configs(recording.data.configs, chosen)
        if missing:
            return _fail(f"error: {scenario.name} needs --configs {missing} too", Exit.BAD_INPUT)

    def write(folder: Path) -> None:
        generate_laws(folder, real, chosen=chosen)
        if recording is not None:
            write_replay(folder, recording, real)

    write_folder(args.out, write, Command.CODEGEN, force=args.force, built=BUILT, scenario=name)
    replay = "" if recording is None else f", a replay of {len(recording.t)} ticks"
    print(f"wrote the laws and the controller ({real}){replay} -> {printed(args.out)}")
    return Exit.OK


def _compare(args: argparse.Namespace) -> int:
    from formation.scenarios.jobs.compare import DEFAULT_OUT, compare, compare_figure

    out = args.out or DEFAULT_OUT
    check_target(out, Command.COMPARE, args.force)
    rows = compare(args.robots, progress=_progress)
    data = {"rows": [asdict(r) for r in rows]}

    def write(folder: Path) -> None:
        write_json(folder / "compare.json", data)
        compare_figure(rows, folder / "compare.png")

    write_folder(out, write, Command.COMPARE, force=args.force)
    if args.json:
        print(json.dumps(data, indent=2))
        return Exit.OK
    print(
        f"{'robots':>6} {'centralized':>12} {'(build)':>9} {'status':>16} {'min gap':>8} "
        f"{'feedback':>9} {'(build)':>8} {'min gap':>8} {'ratio':>7} {'w/ builds':>9}"
    )
    for r in rows:
        print(
            f"{r.robots:>6} {r.centralized_s:>10.3f} s {r.centralized_build_s:>7.2f} s "
            f"{r.centralized_status:>16} {r.centralized_min_gap_m:>6.3f} m "
            f"{r.feedback_s:>7.3f} s {r.feedback_build_s:>6.2f} s {r.feedback_min_gap_m:>6.3f} m "
            f"{r.ratio:>6.0f}x {r.ratio_with_builds:>8.1f}x"
        )
    first = rows[0]
    print(
        f"the feedback's builds, charged to every row: the leader's NLP "
        f"{first.feedback_plan_build_s:.2f} s, the rollout engine "
        f"{first.feedback_engine_build_s:.2f} s"
    )
    print(f"-> {out}")
    return Exit.OK


def _analyze(args: argparse.Namespace) -> int:
    from formation.scenarios.jobs.analyze import (
        DEFAULT_AMPLITUDE,
        DEFAULT_FREQUENCY,
        analysis_figure,
        analysis_table,
        analyze_scenario,
    )

    scenario = load_scenario(args.scenario)
    if args.out is not None:
        check_target(args.out, Command.ANALYZE, args.force, scenario=scenario.name)
    amplitude, frequency = args.disturbance or (DEFAULT_AMPLITUDE, DEFAULT_FREQUENCY)
    analysis = analyze_scenario(scenario, amplitude, frequency)
    data = analysis.to_dict()
    if args.out is not None:

        def write(folder: Path) -> None:
            write_json(folder / "analysis.json", data)
            analysis_figure(analysis, folder / "analysis.png", scenario.formation.w_max)

        write_folder(args.out, write, Command.ANALYZE, force=args.force, scenario=scenario.name)
    print(json.dumps(data, indent=2) if args.json else analysis_table(analysis))
    return Exit.OK


def main(argv: Sequence[str] | None = None) -> int:
    """The ``formation`` command; returns its exit code (see the README: 0 ok, 2 bad input,
    3 no plan, 4 diverged, 130 interrupted, 1 a bug)."""
    args = parser().parse_args(argv)
    commands: dict[str, Callable[[argparse.Namespace], int]] = {
        "scenarios": _scenarios,
        "plan": _plan,
        "codegen": _codegen,
        "run": _run,
        "compare": _compare,
        "sweep": _sweep,
        "analyze": _analyze,
    }
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        return _guarded(commands[args.command], args)


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: object = None,
    line: str | None = None,
) -> None:
    """A library's warning as one line of the command's own (no file, line or source)."""
    print(f"formation: warning: {message}", file=sys.stderr, flush=True)


def _guarded(command: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """``command``'s exit code, every failure mapped to its documented exit code."""
    try:
        return command(args)
    except ScenarioError as e:
        return _fail(f"error: {e}", Exit.BAD_INPUT)
    except CompilerConfigError as e:
        return _fail(f"error: {e}", Exit.BAD_INPUT)
    except KeyboardInterrupt:
        raise  # the caller (formation.__main__) says so and exits 130
    except MemoryError:
        return _fail("error: out of memory; shorten the duration or drop robots", Exit.BAD_INPUT)
    except Exception as e:
        from formation.planner.solve import PlanError  # not before: a given motion plans nothing

        if isinstance(e, PlanError):
            raise_if_interrupted()  # Ipopt reports an interrupt as a failed solve
            return _fail(f"no plan: {e.status}; hint: {e.hint}", Exit.NO_PLAN)
        if os.environ.get("FORMATION_DEBUG"):
            raise
        what = f"{type(e).__name__}: {e}".splitlines()[0]
        return _fail(f"internal error ({what}); FORMATION_DEBUG=1 shows where", Exit.BUG)


def _scenarios(args: argparse.Namespace) -> int:
    names = builtin_names()
    width = max(len(n) for n in names)
    for name in names:
        marker = "*" if name == DEFAULT_SCENARIO else " "
        print(f"{name:<{width}} {marker} {builtin_summary(name)}")
    return Exit.OK


def _fail(message: str, code: int) -> int:
    print(f"formation: {message}", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
