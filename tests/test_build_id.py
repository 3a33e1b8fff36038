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
