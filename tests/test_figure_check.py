"""Every figure a run draws, checked from the artists matplotlib drew, not by eye: each axis
that shows data is labelled with its unit (once per group of shared axes, or by its
categories), and each legend names each thing once."""

import re

import matplotlib.figure
import numpy as np
import pytest
from figure_runs import drawn, figure_title, run_of

pytestmark = pytest.mark.xdist_group("figure_check")  # one worker: the figures drawn once
UNIT = re.compile(r"\[[^\]]+\]")


def _categorical(labels: list[str]) -> bool:
    texts = [t for t in labels if t]
    return bool(texts) and not any(re.fullmatch(r"[−\-+]?[\d.]+(e[−\-+]?\d+)?", t) for t in texts)


def _labelled(ax, which: str) -> bool:  # type: ignore[no-untyped-def]
    shared = ax.get_shared_x_axes() if which == "x" else ax.get_shared_y_axes()
    group = shared.get_siblings(ax)
    labels = [a.get_xlabel() if which == "x" else a.get_ylabel() for a in group]
    return any(UNIT.search(label) for label in labels)


@pytest.mark.parametrize("name", ["obstacle_optimal", "corridor", "formation_change", "crowd"])
def test_every_axis_has_its_unit_and_every_legend_entry_is_unique(name):
    figures = drawn(name)
    assert len(figures) >= 4
    for fig in figures:
        title = figure_title(fig)
        assert title, "every figure has a title"
        legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend())]
        for legend in legends:
            labels = [text.get_text() for text in legend.get_texts()]
            assert len(labels) == len(set(labels)), (title, labels)
        for ax in fig.axes:
            if not ax.get_visible() or not (ax.lines or ax.collections or ax.patches):
                continue
            ax.figure.canvas.draw()  # tick labels exist once drawn
            y_ticks = [t.get_text() for t in ax.get_yticklabels()]
            assert _labelled(ax, "x"), (title, ax.get_title(), "x")
            assert _labelled(ax, "y") or _categorical(y_ticks), (title, ax.get_title(), "y")


@pytest.mark.parametrize("name", ["corridor", "obstacle_optimal"])
def test_no_snapshot_is_cut_at_a_panel_edge_or_drawn_twice(name):
    """corridor's panels split its 25, 50 and 75 s snapshots, drew R4 twice and printed
    "25.0 s" twice; each snapshot now lies wholly in one panel, labelled once."""
    from matplotlib.patches import Circle

    (paths,) = [f for f in drawn(name) if "paths" in figure_title(f)]
    labels = []
    for ax in paths.axes:
        x0, x1 = ax.get_xlim()
        for patch in ax.patches:
            if isinstance(patch, Circle) and patch.get_zorder() == 4:  # a robot, to scale
                x, r = patch.center[0], patch.radius
                assert x0 <= x - r and x + r <= x1, (name, x, (x0, x1))
        labels += [t.get_text() for t in ax.texts if t.get_text().endswith(" s")]
    assert len(labels) == len(set(labels)) >= 5, labels
    steps = {round(float(np.diff(ax.get_xticks())[0]), 9) for ax in paths.axes}
    assert len(steps) == 1  # one tick spacing for every panel


def test_a_crowd_is_drawn_as_distributions_with_its_worst_followers_named():
    """41 robots: no legend of 41 entries. Each figure's legend is short, and the followers
    it names as the worst are those of the largest distance errors."""
    figures = drawn("crowd")
    result = run_of("crowd")
    peak = np.nanmax(np.abs(result.shape_error[..., 0]), axis=0)
    expected = [result.trajectory.names[j + 1] for j in np.argsort(-peak)[:5]]
    for fig in figures:
        legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend())]
        labels = [t.get_text() for legend in legends for t in legend.get_texts()]
        assert len(labels) <= 12, (figure_title(fig), labels)
        named = [label.split()[0] for label in labels if "(worst" in label]
        if named:
            assert named == expected
    assert sum(1 for fig in figures for label in _legend_texts(fig) if "(worst" in label) >= 15


def _legend_texts(fig: matplotlib.figure.Figure) -> list[str]:
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend())]
    return [t.get_text() for legend in legends for t in legend.get_texts()]


def test_the_envelope_is_the_convex_hull():
    from scipy.spatial import ConvexHull

    from formation.scenarios.plots.crowd import _hull

    points = np.random.default_rng(1).normal(size=(300, 2))
    points[7] = np.nan  # a removed robot
    finite = points[np.isfinite(points).all(axis=1)]
    want = {tuple(p) for p in finite[ConvexHull(finite).vertices]}
    assert {tuple(p) for p in _hull(points)} == want
