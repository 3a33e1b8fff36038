"""An exported header and object link only as a pair: the calls' link names carry the export's
build id (a hash of its header and source), so a program compiled against one export's header
and linked with another's object fails to link, naming the id it was compiled for."""

import re
import subprocess
from pathlib import Path

from formation.scenarios.cli.command import main

CALLER = r"""
#include <stdio.h>
#include "formation_controller.h"
int main(void) {
  formation_follower f = {0};
  formation_state s;
  formation_controller_defaults(&f);
  printf("%s %d\n", FORMATION_BUILD_ID,
         formation_controller_init(0, 1.0, &s) == FORMATION_ERROR_NULL);
  return 0;
}
"""


def _export(folder: Path, configs: str) -> str:
    assert main(["codegen", "--out", str(folder), "--configs", configs]) == 0
    subprocess.run(["cc", "-c", "-O0", "formation_controller.c"], cwd=folder, check=True)
    (folder / "caller.c").write_text(CALLER)
    subprocess.run(["cc", "-c", "-std=c99", "caller.c"], cwd=folder, check=True)
    header = (folder / "formation_controller.h").read_text()
    found = re.search(r'#define FORMATION_BUILD_ID "([0-9a-f]{12})"', header)
    assert found
    return found.group(1)


def _link(caller: Path, controller: Path, out: Path) -> subprocess.CompletedProcess[str]:
    command = ["cc", "-o", str(out), str(caller), str(controller), "-lm"]
    return subprocess.run(command, capture_output=True, text=True)


def test_a_header_links_with_its_own_object_and_not_with_another_export_s(tmp_path):
    """Before, every export's calls had the same names: an l-psi header with an l-l object
    linked and ran with the wrong configuration numbers and structure sizes."""
    a, b = tmp_path / "a", tmp_path / "b"
    id_a, id_b = _export(a, "l_psi"), _export(b, "l_l")
    assert id_a != id_b
    matched = _link(a / "caller.o", a / "formation_controller.o", tmp_path / "matched")
    assert matched.returncode == 0, matched.stderr
    ran = subprocess.run([str(tmp_path / "matched")], capture_output=True, text=True, check=True)
    assert ran.stdout.split() == [id_a, "1"]
    crossed = _link(a / "caller.o", b / "formation_controller.o", tmp_path / "crossed")
    assert crossed.returncode != 0
    assert f"formation_controller_init_b{id_a}" in crossed.stderr


def test_the_same_export_has_the_same_id(tmp_path):
    """The id is the export's content: written twice, the same; so a rebuilt object still
    links with the header it was exported with."""
    assert _export(tmp_path / "a", "l_psi") == _export(tmp_path / "b", "l_psi")


def test_a_shared_library_of_an_export_shows_its_three_calls_only(tmp_path):
    """Every kernel was a global symbol: a double and a float export loaded in one process
    bound to each other's kernels, and the float follower's command came from the double
    kernels with FORMATION_OK (review)."""
    folder = tmp_path / "x"
    assert main(["codegen", "--out", str(folder), "--configs", "l_psi"]) == 0
    built = ["cc", "-std=c99", "-fPIC", "-shared", "-o", "libx.so", "formation_controller.c"]
    subprocess.run([*built, "-lm"], cwd=folder, check=True)
    listed = subprocess.run(
        ["nm", "-D", "--defined-only", "libx.so"],
        cwd=folder,
        capture_output=True,
        text=True,
        check=True,
    )
    names = sorted(line.split()[-1] for line in listed.stdout.splitlines() if line.strip())
    assert [re.sub(r"_b[0-9a-f]{12}$", "", n) for n in names] == [
        "formation_controller_defaults",
        "formation_controller_init",
        "formation_controller_step",
    ]


def test_a_caller_s_casadi_real_does_not_change_the_structures_it_shares(tmp_path):
    """The header's formation_real was casadi_real, which a caller may define: compiled with
    -Dcasadi_real=float against a double export, its structures had another layout and the
    step crashed. They are this export's type whatever casadi_real is; an object built with
    another casadi_real does not compile."""
    folder = tmp_path / "x"
    _export(folder, "l_psi")
    subprocess.run(
        ["cc", "-c", "-std=c99", "-Dcasadi_real=float", "caller.c"], cwd=folder, check=True
    )
    linked = _link(folder / "caller.o", folder / "formation_controller.o", tmp_path / "mixed")
    assert linked.returncode == 0, linked.stderr
    ran = subprocess.run([str(tmp_path / "mixed")], capture_output=True, text=True, check=True)
    assert ran.stdout.split()[1] == "1"
    wrong = subprocess.run(
        ["cc", "-c", "-std=c99", "-Dcasadi_real=float", "formation_controller.c"],
        cwd=folder,
        capture_output=True,
        text=True,
    )
    assert wrong.returncode != 0 and "formation_real_is_casadi_real" in wrong.stderr
