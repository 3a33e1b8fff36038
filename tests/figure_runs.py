"""The runs and drawn figures the figure checks share (``test_figure_check.py``,
``test_figure_layout.py``): each built-in run and drawn once per test process."""

import functools
import math
import tempfile
from pathlib import Path
from unittest import mock

import matplotlib.figure

from formation.scenarios import RunResult, load_scenario, loads_scenario, run
from formation.scenarios.cli import main
from formation.scenarios.plots.figures import write_figures

CHECKED = (
    "obstacle_optimal",
    "crossing",
    "crossing_turn",
    "obstacle_line",
    "corridor",
    "formation_change",
    "v_turns",
    "crowd",
)
"""Built-ins (and a crowd) whose every figure is checked for overlaps and cut obstacles."""

SWEEP = "sweep"
"""``drawn``'s name of a one-seed sweep's ``sweep.png`` (of ``lines_and_arcs``, two settings)."""


def crowd(robots: int = 41) -> str:
    """A leader and ``robots - 1`` l–ψ followers on arcs behind it, in seven rays."""
    head = 'name = "crowd"\nduration = 6.0\ndt = 0.01\n[robot]\nd = 0.1\nradius = 0.05\n'
    lines = [head + '[leader]\nname = "R0"\nstart = [0.0, 0.0, 0.0]\nv = 0.5\nw = 0.1']
    for i in range(1, robots):
        ray, ring = i % 7, i // 7
        lines.append(
            f'[[followers]]\nname = "R{i}"\nlaw = "l-psi"\nleader = "R0"\n'
            f"l = {0.6 + 0.25 * ring}\npsi = {math.remainder(2.2 + 0.3 * ray, math.tau):.9f}\n"
            f"start = [{-1.0 - 0.25 * ring - 0.01 * i}, {-0.9 + 0.3 * ray}, 0.0]"
        )
    return "\n".join(lines) + "\n"


@functools.cache
def run_of(name: str) -> RunResult:
    """One run of a built-in (or of the ``crowd``) for every test here (corridor's takes a
    while)."""
    return run(loads_scenario(crowd()) if name == "crowd" else load_scenario(name))


@functools.cache
def drawn(name: str) -> tuple[matplotlib.figure.Figure, ...]:
    """Every figure ``write_figures`` drew for ``name``, drawn once for every test here (only
    read by them)."""
    figures = []
    save = matplotlib.figure.Figure.savefig

    def kept(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        figures.append(self)
        return save(self, *args, **kwargs)

    with (
        tempfile.TemporaryDirectory() as folder,
        mock.patch.object(matplotlib.figure.Figure, "savefig", kept),
    ):
        if name == SWEEP:
            args = ["lines_and_arcs", "--set", "robot.d=0.2,0.3", "--workers", "1"]
            assert main(["sweep", *args, "--out", str(Path(folder) / "s")]) == 0
        else:
            write_figures(run_of(name), Path(folder))
    return tuple(figures)


def figure_title(fig: matplotlib.figure.Figure) -> str:
    """The figure's title: its suptitle, or its first axes' (paths.png's, over its axes)."""
    first = fig.axes[0] if fig.axes else None
    if fig.get_suptitle() or first is None:
        return fig.get_suptitle()
    return first.get_title(loc="left") or first.get_title()
