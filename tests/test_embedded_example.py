"""What an engineer integrates from the generated README alone: its 50 Hz follower example
(``follower.c``) compiled with every warning an error, in double and float, and run against its
simulated leader; ``codegen --configs`` exporting only the configurations asked for; and the
generated text coming from the template files, rendered strictly."""

import re
import shutil
import subprocess
from importlib import resources
from pathlib import Path

import pytest

from formation.control.engine import embed, export, replay, source
from formation.control.engine.export import (
    UnknownConfig,
    chosen_configs,
    config_key,
    missing_configs,
)
from formation.control.engine.template import TemplateError, fill, render
from formation.control.interface import header
from formation.control.laws.follower import Config, Kind, configs
from formation.scenarios import load_scenario
from formation.scenarios.cli import main
from formation.scenarios.jobs.replay import scenario_recording

CC = shutil.which("cc")
STRICT = "-std=c99 -Wall -Wextra -Wpedantic -Werror -O2"
ROOT = Path(__file__).resolve().parent.parent


def _export(folder: Path, *flags: str) -> Path:
    assert main(["codegen", "--out", str(folder), *flags]) == 0
    return folder


def _follower(folder: Path) -> str:
    built = subprocess.run(
        ["make", "-s", "follower", f"CFLAGS={STRICT}"], cwd=folder, capture_output=True, text=True
    )
    assert built.returncode == 0 and not built.stderr, built.stderr
    ran = subprocess.run(["./follower"], cwd=folder, capture_output=True, text=True, timeout=60)
    assert ran.returncode == 0, ran.stdout + ran.stderr
    return ran.stdout


def _final(out: str) -> dict[str, float]:
    words = out.splitlines()[-1].split()
    return {words[k]: float(words[k + 1]) for k in range(0, len(words), 2)}


@pytest.mark.skipif(CC is None or shutil.which("make") is None, reason="needs cc and make")
@pytest.mark.parametrize("real", ["double", "float"])
def test_the_readmes_50_hz_follower_compiles_strictly_and_holds_its_shape(tmp_path, real):
    flags = ["--configs", "l_psi_stop"] + (["--float"] if real == "float" else [])
    folder = _export(tmp_path / real, *flags)
    out = _follower(folder)
    statuses = re.findall(r"status +(\d+)", out)
    # The ten ticks without the leader are refused (FORMATION_ERROR_MEASUREMENT), and the loop
    # goes on; it holds l = 1 m, psi = 2.4 rad once the leader has stopped, and stops too.
    assert statuses.count("8") == 10 and set(statuses) == {"0", "8"}
    final = _final(out)
    assert abs(final["l"] - 1.0) < 0.02 and abs(final["psi"] - 2.4) < 0.02
    assert abs(final["v"]) < 0.02 and abs(final["w"]) < 0.02
    readme = (folder / "README.md").read_text()
    block = readme.split("```c\n", 1)[1].split("```", 1)[0]
    assert block == (folder / "follower.c").read_text()
    assert f"`casadi_real` is `{real}`" in readme


@pytest.mark.skipif(CC is None or shutil.which("make") is None, reason="needs cc and make")
def test_an_export_of_some_configurations_commands_what_the_whole_export_does(tmp_path):
    one = _export(tmp_path / "one", "--configs", "l_psi_stop")
    law = _export(tmp_path / "law", "--configs", "l_psi*")
    whole = _export(tmp_path / "whole")
    header = (one / "formation_controller.h").read_text()
    assert "#define FORMATION_CONFIGS 1\n" in header
    assert "FORMATION_CONFIG_L_PSI_STOP = 0" in header and "FORMATION_CONFIG_L_L" not in header
    law_header = (law / "formation_controller.h").read_text()
    assert "FORMATION_CONFIG_L_PSI_SWITCH_STOP_GUARD" in law_header
    assert "FORMATION_CONFIG_TRAIL" not in law_header
    assert "- `FORMATION_CONFIG_L_PSI_STOP` (`l_psi_stop`)" in (one / "README.md").read_text()
    size = {f: (f / "formation_controller.c").stat().st_size for f in (one, law, whole)}
    assert size[one] < size[law] < size[whole]
    # The same kernel, numbered 0 in one export and 1 in the other: the same commands, bit for bit.
    assert _follower(one) == _follower(law) == _follower(whole)


def test_configs_are_named_as_the_header_names_them_or_by_pattern():
    assert chosen_configs(["l_psi_switch"]) == (Config(Kind.L_PSI, switch=True),)
    # "trail" is the plain configuration; "trail*" the law's every one.
    assert chosen_configs(["trail", " L_L "]) == (Config(Kind.L_L), Config(Kind.TRAIL))
    assert len(chosen_configs(["trail*"])) == 6 and len(chosen_configs(["l_l*"])) == 4
    assert [config_key(c) for c in chosen_configs(["l_obstacle*"])] == [
        "l_obstacle",
        "l_obstacle_stop",
    ]
    assert all(c.stop and c.guard for c in chosen_configs(["*stop_guard"]))
    with pytest.raises(UnknownConfig) as refused:
        chosen_configs(["l_psi", "lpsi", "x*"])
    assert refused.value.names == ("lpsi", "x*")
    assert "l_psi_switch_stop_guard" in str(refused.value)
    with pytest.raises(UnknownConfig):
        chosen_configs([])
    with pytest.raises(ValueError, match="each once"):
        export.ExportedKernels(chosen=())


def test_an_unknown_configuration_exits_2_listing_the_valid_ones(tmp_path, capsys):
    with pytest.raises(SystemExit) as stopped:
        main(["codegen", "--out", str(tmp_path / "c"), "--configs", "l_psi,nope"])
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert "unknown configuration nope; valid: l_psi, l_psi_stop" in err
    assert not (tmp_path / "c").exists()


def test_a_replay_needs_its_scenarios_configurations(tmp_path, capsys):
    out = tmp_path / "c"
    args = ["codegen", "--out", str(out), "--scenario", "obstacle_line", "--configs", "l_l*"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("formation: error: obstacle_line needs --configs l_psi")
    assert not out.exists()


def test_a_template_and_its_fields_must_agree():
    assert fill("a @X@ b @Y_2@ @X@", {"X": "1", "Y_2": "$(CC) @Z@"}) == "a 1 b $(CC) @Z@ 1"
    with pytest.raises(TemplateError) as missing:
        fill("@X@ @Y@", {"X": "1"})
    assert missing.value.missing == frozenset({"Y"}) and not missing.value.unused
    with pytest.raises(TemplateError) as unused:
        render("main.c.in", {"REAL": "double"})
    assert unused.value.unused == frozenset({"REAL"})


def test_the_generated_c_is_written_from_the_installed_template_files():
    installed = resources.files("formation.control.engine").joinpath("templates")
    names = {p.name for p in (ROOT / "control" / "engine" / "templates").iterdir()}
    assert names == {p.name for p in installed.iterdir() if p.name.endswith(".in")}
    assert {"formation_controller.h.in", "Makefile.in", "README.md.in", "follower.c.in"} <= names
    # No C, Makefile or README text is a Python string any more.
    for module in (embed, export, source, replay, header):
        text = Path(module.__file__ or "").read_text()
        for marker in ("#include", "typedef struct", "$(CC)", "## ", "#define"):
            assert marker not in text, (module.__name__, marker)


def test_the_docs_show_the_follower_example_as_it_is_generated():
    page = (ROOT / "docs" / "generated-c.md").read_text()
    begin = "<!-- follower.c: control/engine/templates/follower.c.in -->\n```c\n"
    shown = page.split(begin, 1)[1].split("```\n<!-- end follower.c -->", 1)[0]
    assert shown == render("follower.c.in", {})


@pytest.mark.skipif(CC is None or shutil.which("make") is None, reason="needs cc and make")
def test_a_replay_of_an_export_of_its_configurations_alone_is_bit_for_bit(tmp_path):
    """lines_and_arcs' followers (l-psi and l-l) exported alone, renumbered: the replay finds
    each by its name and commands what the rollout commanded."""
    recording = scenario_recording(load_scenario("lines_and_arcs"))
    needed = missing_configs(recording.data.configs, ())
    assert 1 < len(needed.split(",")) < len(configs())
    out = tmp_path / "c"
    args = ["codegen", "--out", str(out), "--scenario", "lines_and_arcs", "--configs", needed]
    assert main(args) == 0
    header = (out / "formation_controller.h").read_text()
    assert f"#define FORMATION_CONFIGS {len(needed.split(','))}\n" in header
    subprocess.run(["make", "-s", "replay", f"CFLAGS={STRICT}"], cwd=out, check=True)
    done = subprocess.run(["./replay"], cwd=out, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    got = (out / "commands.csv").read_text().splitlines()
    assert got == (out / "expected.csv").read_text().splitlines()


def test_an_export_without_the_examples_configuration_says_so_when_it_is_built(tmp_path):
    """``--configs 'trail*'`` wrote a follower.c that failed on an undeclared name."""
    folder = _export(tmp_path / "c", "--configs", "trail*")
    built = subprocess.run(
        ["make", "-s", "follower", f"CFLAGS={STRICT}"], cwd=folder, capture_output=True, text=True
    )
    first = next(line for line in built.stderr.splitlines() if "error" in line)
    assert built.returncode != 0 and "#error" in first and "--configs l_psi_stop" in first
    header = (folder / "formation_controller.h").read_text()
    assert "FORMATION_HAS_CONFIG_TRAIL 1" in header and "HAS_CONFIG_L_PSI_STOP" not in header
