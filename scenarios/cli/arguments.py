"""The ``formation`` command's arguments: the parser, its argument types, the exit codes."""

import argparse
import enum
import math
from pathlib import Path
from typing import NoReturn

from formation.control.engine.export import UnknownConfig, chosen_configs
from formation.control.laws.follower import Config
from formation.scenarios.spec.errors import shown
from formation.scenarios.spec.load import DEFAULT_SCENARIO


class Exit(enum.IntEnum):
    """The command's exit codes (documented in the README)."""

    OK = 0
    BUG = 1
    BAD_INPUT = 2
    NO_PLAN = 3
    DIVERGED = 4
    INTERRUPTED = 130


MAX_SEEDS = 10_000


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error as one line and exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(Exit.BAD_INPUT, f"formation: error: {message} (see {self.prog} --help)\n")


def parser() -> argparse.ArgumentParser:
    """The ``formation`` command's argument parser."""
    top = _Parser(prog="formation", description="Plan and control formations of mobile robots.")
    top.add_argument("--version", action=_Version, nargs=0, help="show the version and exit")
    commands = top.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run_p = commands.add_parser("run", help="simulate a scenario and write its results")
    run_p.add_argument(
        "scenario",
        nargs="?",
        default=DEFAULT_SCENARIO,
        help=f"a scenario file or built-in name (default: {DEFAULT_SCENARIO})",
    )
    run_p.add_argument("--out", type=Path, help="output folder (default: runs/NAME)")
    _force(run_p)
    run_p.add_argument("--no-plots", action="store_true", help="write no figures")
    run_p.add_argument(
        "--animate", action="store_true", help="also write an animation (GIF, or MP4 with ffmpeg)"
    )
    run_p.add_argument(
        "--mcap", action="store_true", help="also write run.mcap, which opens in Foxglove"
    )
    run_p.add_argument("--json", action="store_true", help="print the summary as JSON")
    run_p.add_argument("--verbose", action="store_true", help="show the solver's iterations")
    plan_p = commands.add_parser("plan", help="plan a scenario's leader and write the plan alone")
    plan_p.add_argument("scenario", help="a scenario file or built-in name with leader.goal")
    plan_p.add_argument("--out", type=Path, help="output folder (default: runs/NAME-plan)")
    _force(plan_p)
    plan_p.add_argument("--json", action="store_true", help="print the summary as JSON")
    plan_p.add_argument("--verbose", action="store_true", help="show the solver's iterations")
    code_p = commands.add_parser(
        "codegen", help="write the laws and the whole follower controller as embeddable C"
    )
    code_p.add_argument("--out", type=Path, required=True, help="output folder")
    code_p.add_argument(
        "--scenario", help="also write a replay of this scenario's rollout (make replay, make arm)"
    )
    _force(code_p)
    code_p.add_argument(
        "--float", action="store_true", help="casadi_real = float (for microcontrollers)"
    )
    code_p.add_argument(
        "--configs",
        type=_configs,
        help="export only these configurations, comma-separated: names (l_psi_switch, ...) or "
        "patterns ('trail*': a law's every one); default: all",
    )
    cmp_p = commands.add_parser(
        "compare", help="time the centralized plan of all robots against leader plan + feedback"
    )
    cmp_p.add_argument(
        "--robots", type=_sizes, default=[2, 3, 6, 12], help="team sizes (default: 2,3,6,12)"
    )
    cmp_p.add_argument("--json", action="store_true", help="print the rows as JSON")
    cmp_p.add_argument(
        "--out",
        type=Path,
        help="output folder for compare.json, compare.png (default: runs/compare)",
    )
    _force(cmp_p)
    sweep_p = commands.add_parser(
        "sweep", help="roll a scenario out over settings and seeds, in parallel"
    )
    sweep_p.add_argument("scenario", help="a scenario file or built-in name")
    sweep_p.add_argument(
        "--set",
        dest="axes",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="a scenario key and its values (TOML), e.g. sensing.noise_l=0,0.01; repeatable",
    )
    sweep_p.add_argument("--seeds", type=int, default=1, help="noise seeds per setting (default 1)")
    sweep_p.add_argument("--out", type=Path, help="output folder (default: runs/NAME-sweep)")
    _force(sweep_p)
    sweep_p.add_argument("--workers", type=int, help="local workers (default: one per core)")
    sweep_p.add_argument("--scheduler", help="address of a Dask scheduler to run on")
    sweep_p.add_argument("--no-plots", action="store_true", help="write no figure")
    an_p = commands.add_parser(
        "analyze", help="predict how a leader disturbance spreads through the formation"
    )
    an_p.add_argument("scenario", help="a scenario file or built-in name")
    an_p.add_argument(
        "--disturbance",
        type=_disturbance,
        default=None,
        metavar="AMPLITUDE,FREQUENCY",
        help="the leader's turn-rate disturbance: rad/s, Hz (default 0.1,0.2)",
    )
    an_p.add_argument("--json", action="store_true", help="print the analysis as JSON")
    an_p.add_argument("--out", type=Path, help="write analysis.json and analysis.png here")
    _force(an_p)
    commands.add_parser("scenarios", help="list the built-in scenarios")
    return top


DISTURBANCE_FREQUENCIES = (1e-4, 1e3)
"""Hz: slower, the formation's drift modes make the response singular; faster, no robot."""
MAX_DISTURBANCE = 1e3
"""rad/s."""


def _disturbance(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        amplitude, frequency = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not AMPLITUDE,FREQUENCY") from None
    if (
        not (math.isfinite(amplitude) and math.isfinite(frequency))
        or amplitude <= 0
        or frequency <= 0
    ):
        raise argparse.ArgumentTypeError(f"{text!r}: both must be positive and finite")
    low, high = DISTURBANCE_FREQUENCIES
    if not low <= frequency <= high or amplitude > MAX_DISTURBANCE:
        raise argparse.ArgumentTypeError(
            f"{text!r}: the frequency must be {low:g}-{high:g} Hz and the amplitude at most "
            f"{MAX_DISTURBANCE:g} rad/s"
        )
    return amplitude, frequency


def _force(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--force",
        action="store_true",
        help="also replace the output of another formation command (never a foreign folder)",
    )


class _Version(argparse.Action):
    """``--version``: the installed package's version, looked up only when asked for (reading
    the package's metadata costs every command a tenth of a second)."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: object,
        option_string: str | None = None,
    ) -> None:
        from formation import __version__

        print(f"formation {__version__}")
        parser.exit()


def _configs(text: str) -> tuple[Config, ...]:
    try:
        return chosen_configs([part for part in text.split(",") if part.strip()])
    except UnknownConfig as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _sizes(text: str) -> list[int]:
    try:
        sizes = [int(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a list of team sizes: {text!r}") from None
    if not sizes or min(sizes) < 2 or max(sizes) > 1000:
        raise argparse.ArgumentTypeError(f"team sizes must lie in [2, 1000] (got {shown(text)})")
    return sizes
