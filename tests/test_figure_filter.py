"""The safety filter's interventions on the figures: laws.png bands each robot where its filter
changed its command and stars the largest change; motion.png has a row for them, the law's
command where changed and the star; a run where the filter changed nothing draws none."""

import functools
from pathlib import Path
from unittest import mock

import matplotlib.figure
import numpy as np
import pytest
from matplotlib.colors import to_hex

from formation.control.laws.barrier import Status
from formation.scenarios import RunResult, load_scenario, run
from formation.scenarios.plots.figures import write_figures
from formation.scenarios.plots.interventions import FILTER_COLOUR, LAW_COMMAND, spans

pytestmark = pytest.mark.xdist_group("figure_filter")


@functools.cache
def _run(name: str) -> RunResult:
    return run(load_scenario(name))


def _drawn(name: str, folder: Path) -> dict[str, matplotlib.figure.Figure]:
    """``write_figures``' figures for ``name`` by file name."""
    figures = {}
    save = matplotlib.figure.Figure.savefig

    def kept(self, path, *args, **kwargs):  # type: ignore[no-untyped-def]
        figures[Path(path).name] = self
        return save(self, path, *args, **kwargs)

    with mock.patch.object(matplotlib.figure.Figure, "savefig", kept):
        write_figures(_run(name), folder)
    return figures


def _filter_bands(ax) -> list[tuple[float, float]]:  # type: ignore[no-untyped-def]
    """``(y0, height)`` of each band of the filter's colour on ``ax``."""
    found = []
    for collection in ax.collections:
        colours = {to_hex(c, keep_alpha=False) for c in collection.get_facecolors()}
        if colours == {FILTER_COLOUR}:
            ys = np.concatenate([p.vertices[:, 1] for p in collection.get_paths()])
            found.append((float(ys.min()), float(np.ptp(ys))))
    return found


def test_the_figures_mark_where_each_robot_s_filter_changed_its_command(tmp_path):
    result = _run("v_turns")
    record = result.summary.safety_filter
    assert record is not None and record.robot is not None and len(record.robots) == 5
    figures = _drawn("v_turns", tmp_path)
    (laws,) = figures["laws.png"].axes
    rows = sorted(round(y0) for y0, _ in _filter_bands(laws))
    assert rows == [0, 1, 2, 3, 4]  # one band per robot, under its law
    legend = [t.get_text() for t in laws.get_legend().get_texts()]
    star = f"largest filter change: {record.robot} at {record.t:.2f} s"
    assert any(text.startswith(star) for text in legend)
    events, v_ax, _ = figures["motion.png"].axes
    assert "filter acted" in [t.get_text() for t in events.get_yticklabels()]
    dashed = [line for line in v_ax.lines if line.get_linestyle() == LAW_COMMAND]
    assert len(dashed) == 5  # each robot's law command where its filter changed it
    legend = [t.get_text() for t in v_ax.get_legend().get_texts()]
    assert any(text.startswith(star) for text in legend)


def test_the_bands_are_the_samples_the_filter_changed():
    trajectory = _run("v_turns").trajectory
    assert trajectory.filtered is not None
    changed = trajectory.filtered[:, 3] != Status.NOMINAL
    drawn = spans(changed, trajectory.t)
    covered = np.zeros(len(trajectory.t), dtype=bool)
    for start, width in drawn:
        covered |= (trajectory.t >= start - 1e-9) & (trajectory.t <= start + width + 1e-9)
    assert covered[changed].all() and len(drawn) >= 2


def test_a_run_the_filter_left_alone_draws_no_filter_marks(tmp_path):
    assert _run("crossing").summary.safety_filter.samples == 0
    figures = _drawn("crossing", tmp_path)
    (laws,) = figures["laws.png"].axes
    assert _filter_bands(laws) == []
    events = figures["motion.png"].axes[0]
    assert "filter acted" not in [t.get_text() for t in events.get_yticklabels()]
