"""The exported controller on a robot's processor: ``formation codegen --scenario`` of a built-in,
replayed on the host (double and float) and on a Cortex-M4F under QEMU (``make arm``). Measures
how far each replay's commands are from the rollout's, the code size of the controller alone
(text, data, bss), the stack's high-water mark, the instructions per follower step (QEMU's
``-icount``: instructions, not the cycles of a real core) and, on the host, the time of one
replay step (its reading and writing included) against one follower step of the rollout
engine. Also the controller's code size on the Cortex-M4F (``arm-none-eabi-size`` of
``formation_controller_arm.o``, text) for the whole export and for each configuration exported
alone (``codegen --configs NAME``), double and float, and ``source_sha256``: the hash of the
exported controller it measured (:func:`source_sha256`; tests/test_embedded_results.py fails
when today's export differs, so a stale table cannot pass). Prints JSON; ``--out FILE`` also
writes it (``benchmarks/results/embedded.json``)."""

import argparse
import hashlib
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from results_file import report

from formation.control.engine.embed import Real, generate_laws
from formation.control.engine.export import config_key
from formation.control.engine.simulator import Simulator
from formation.control.laws.follower import Config, configs
from formation.scenarios import load_scenario
from formation.scenarios.cli import main
from formation.scenarios.jobs.observer import driven
from formation.scenarios.jobs.pipeline import leader_motion

MEASURED = ("formation_controller.h", "formation_controller.c")
"""The files of an export whose code the table measures."""
REFRESH = "python benchmarks/embedded.py --out benchmarks/results/embedded.json"
"""How to measure the table again (needs arm-none-eabi-gcc and qemu-system-arm)."""


def source_sha256(exports: dict[str, Path]) -> str:
    """The SHA-256 of the controller's source in the whole export's folders, by precision
    (``double``, then ``float``)."""
    digest = hashlib.sha256()
    for real in ("double", "float"):
        for name in MEASURED:
            digest.update((exports[real] / name).read_bytes())
    return digest.hexdigest()


def current_source_sha256() -> str:
    """:func:`source_sha256` of the export ``formation codegen`` writes today."""
    with tempfile.TemporaryDirectory() as scratch:
        folders = {real: Path(scratch) / real for real in ("double", "float")}
        generate_laws(folders["double"], "double")
        generate_laws(folders["float"], "float")
        return source_sha256(folders)


def _commands(path: Path) -> np.ndarray:
    rows = [line.split(",") for line in path.read_text().splitlines()[1:]]
    return np.array([[float(r[2]), float(r[3])] for r in rows])


def _sizes(report: str) -> dict[str, dict[str, int]]:
    found = {}
    for line in report.splitlines():
        parts = line.split()
        if len(parts) == 6 and parts[0].isdigit():
            found[parts[5]] = {"text": int(parts[0]), "data": int(parts[1]), "bss": int(parts[2])}
    return found


def _export(folder: Path, name: str, real: str) -> Path:
    out = folder / real
    flags = ["--float"] if real == "float" else []
    if main(["codegen", "--out", str(out), "--scenario", name, *flags]) != 0:
        raise SystemExit(f"codegen --scenario {name} failed")
    return out


def _host(out: Path, repeats: int) -> dict[str, Any]:
    subprocess.run(["make", "-s", "replay"], cwd=out, check=True)
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(["./replay"], cwd=out, check=True)
        best = min(best, time.perf_counter() - start)
    got, want = _commands(out / "commands.csv"), _commands(out / "expected.csv")
    return {"max_abs_difference": float(np.abs(got - want).max()), "replay_s": best}


def _arm(out: Path) -> dict[str, Any]:
    report = subprocess.run(
        ["make", "-s", "arm"], cwd=out, check=True, capture_output=True, text=True
    ).stdout
    figures = dict(line.split() for line in report.splitlines() if len(line.split()) == 2)
    got, want = _commands(out / "commands_arm.csv"), _commands(out / "expected.csv")
    sizes = _sizes(report)
    return {
        "max_abs_difference": float(np.abs(got - want).max()),
        "controller_size": sizes["formation_controller_arm.o"],
        "replay_size": sizes["replay_arm.elf"],
        "stack_bytes": int(figures["stack_bytes"]),
        "instructions_per_step": float(figures["instructions_per_step"]),
    }


def _arm_text(folder: Path, real: Real, chosen: tuple[Config, ...]) -> int:
    """The text of ``formation_controller_arm.o`` (bytes) of an export of ``chosen``, built as
    the folder's Makefile builds it."""
    generate_laws(folder, real, chosen=chosen)
    subprocess.run(["make", "-s", "formation_controller_arm.o"], cwd=folder, check=True)
    done = subprocess.run(
        ["arm-none-eabi-size", "formation_controller_arm.o"],
        cwd=folder,
        check=True,
        capture_output=True,
        text=True,
    )
    return _sizes(done.stdout)["formation_controller_arm.o"]["text"]


def code_sizes(scratch: Path) -> dict[str, dict[str, int]]:
    """The controller's text on the Cortex-M4F by build: ``all`` the whole export, then each
    configuration alone (by its ``--configs`` name)."""
    sizes: dict[str, dict[str, int]] = {}
    for real in ("double", "float"):
        typed: Real = "float" if real == "float" else "double"
        by_export = {"all": _arm_text(scratch / real / "all", typed, configs())}
        for config in configs():
            key = config_key(config)
            by_export[key] = _arm_text(scratch / real / key, typed, (config,))
        sizes[real] = by_export
    return sizes


def _engine_step_s(name: str, repeats: int) -> float:
    """The rollout engine's time per follower step of the scenario (best of ``repeats``)."""
    scenario = load_scenario(name)
    motion = driven(scenario, leader_motion(scenario)[0])
    simulator = Simulator(scenario.formation, scenario.loop_settings, backend="c")
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        simulator.run(motion, scenario.initial_poses(), scenario.dt, scenario.steps)
        best = min(best, time.perf_counter() - start)
    followers = len(scenario.formation.followers)
    return best / (followers * (scenario.steps + 1))


def measure(name: str, repeats: int) -> dict[str, Any]:
    arm = all(shutil.which(t) for t in ("arm-none-eabi-gcc", "qemu-system-arm"))
    result: dict[str, Any] = {"scenario": name}
    with tempfile.TemporaryDirectory() as scratch:
        for real in ("double", "float"):
            out = _export(Path(scratch), name, real)
            host = _host(out, repeats)
            steps = len(_commands(out / "expected.csv"))
            host["replay_s_per_step"] = host.pop("replay_s") / steps
            result[real] = {"steps": steps, "host": host, "arm": _arm(out) if arm else None}
        if arm:
            result["code_text"] = code_sizes(Path(scratch) / "sizes")
            sizes = Path(scratch) / "sizes"
            result["source_sha256"] = source_sha256(
                {r: sizes / r / "all" for r in ("double", "float")}
            )
    engine = _engine_step_s(name, repeats)
    result["engine_follower_step_s"] = engine
    result["replay_step_over_engine_step"] = result["double"]["host"]["replay_s_per_step"] / engine
    return result


def main_() -> None:
    args = argparse.ArgumentParser(description=__doc__)
    args.add_argument("--scenario", default="obstacle_line")
    args.add_argument("--repeats", type=int, default=5)
    args.add_argument("--out", type=Path, help="also write the JSON here")
    options = args.parse_args()
    result = measure(options.scenario, options.repeats)
    report(result, options.out)
    sys.stdout.flush()


if __name__ == "__main__":
    main_()
