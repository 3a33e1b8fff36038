"""The safety filter's interventions on the figures: laws.png bands each robot where its filter
changed its command and stars the largest change; motion.png has a row for them, the law's
command where changed and the star; a run where the filter changed nothing draws none."""

import functools
from importlib import resources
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
from formation.scenarios.spec.load import loads_scenario

pytestmark = pytest.mark.xdist_group("figure_filter")


@functools.cache
def _run(name: str) -> RunResult:
    return run(load_scenario(name))


def _drawn(name: str, folder: Path) -> dict[str, matplotlib.figure.Figure]:
    """``write_figures``' figures for ``name`` by file name."""
    return _figures(_run(name), folder)


def _figures(result: RunResult, folder: Path) -> dict[str, matplotlib.figure.Figure]:
    """``write_figures``' figures for ``result`` by file name."""
    figures = {}
    save = matplotlib.figure.Figure.savefig

    def kept(self, path, *args, **kwargs):  # type: ignore[no-untyped-def]
        figures[Path(path).name] = self
        return save(self, path, *args, **kwargs)

    with mock.patch.object(matplotlib.figure.Figure, "savefig", kept):
        write_figures(result, folder)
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


def test_the_starred_robot_s_curve_is_drawn_above_the_others(tmp_path):
    """v_turns' star is R1's at 5.68 s, but R1 was drawn first and R3 (0.138 m/s against R1's
    0.132) covered it: the star sat on R3's curve."""
    record = _run("v_turns").summary.safety_filter
    _, v_ax, w_ax = _drawn("v_turns", tmp_path)["motion.png"].axes
    for ax in (v_ax, w_ax):
        curves = [line for line in ax.lines if line.get_linestyle() == "-"]
        names = _run("v_turns").trajectory.names
        starred = curves[names.index(record.robot)]
        assert all(starred.get_zorder() > c.get_zorder() for c in curves if c is not starred)


def test_the_events_caption_says_which_rows_count_which_robots(tmp_path):
    events = _drawn("v_turns", tmp_path)["motion.png"].axes[0]
    caption = events.get_title(loc="left")
    assert "any follower" in caption and "the leader included" in caption


def test_a_filter_that_never_acted_says_it_was_on(tmp_path):
    """crossing_turn: the filter ran and changed nothing; motion.png looked as if it were off."""
    assert _run("crossing_turn").summary.safety_filter.samples == 0
    events = _drawn("crossing_turn", tmp_path)["motion.png"].axes[0]
    assert "filter on, never acted" in [t.get_text() for t in events.get_yticklabels()]


def test_where_a_filter_braked_is_in_the_summary_and_on_the_figures(tmp_path):
    """v_turns braked twice (braking_samples 2) and nothing said who or when."""
    result = _run("v_turns")
    record, status = result.summary.safety_filter, result.trajectory.filtered
    braked = status == Status.BRAKING
    assert record.braking_samples > 0
    for r, name in enumerate(result.trajectory.names):
        acted = record.robots.get(name)
        count = int(braked[:, r].sum())
        assert (0 if acted is None else acted.braking_samples) == count
        if count:
            assert acted.braking_first_t == round(float(result.trajectory.t[braked[:, r]][0]), 9)
    figures = _drawn("v_turns", tmp_path)
    (laws,) = figures["laws.png"].axes
    crosses = [line for line in laws.lines if line.get_marker() == "X"]
    assert sum(len(line.get_xdata()) for line in crosses) == int(braked.sum())
    events = figures["motion.png"].axes[0]
    assert "filter braked" in [t.get_text() for t in events.get_yticklabels()]
    assert "filter braked: no safe command" in [t.get_text() for t in laws.get_legend().get_texts()]


def test_a_run_with_the_filter_off_says_so(tmp_path):
    source = load_scenario("crossing_turn").source
    text = resources.files("formation.scenarios").joinpath(source).read_text()
    result = run(loads_scenario(text + "\n[safety_filter]\nenabled = false\n", "off.toml"))
    assert result.summary.safety_filter.line() == "safety filter: off"
    events = _figures(result, tmp_path)["motion.png"].axes[0]
    assert "filter off" in [t.get_text() for t in events.get_yticklabels()]
