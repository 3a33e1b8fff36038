"""Every figure a run draws, checked for its layout from the boxes matplotlib drew: no text
overlaps another or a marker, no obstacle is cut at an axes' edge, no bands overlap, no
marker sits on a robot, and no text is smaller than 14 px."""

import matplotlib.figure
import numpy as np
import pytest
from figure_runs import CHECKED, SWEEP, drawn, figure_title

pytestmark = pytest.mark.xdist_group("figure_check")  # one worker: the figures drawn once


def _drawn_boxes(fig: matplotlib.figure.Figure):  # type: ignore[no-untyped-def]
    """In pixels, as drawn: each text's box and the legend it belongs to (None), each
    legend's frame, and the markers drawn alone (switch marks)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.text import Annotation, Text
    from matplotlib.transforms import Bbox

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    undrawn = set()  # tick labels outside the view are laid out but never drawn
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            low, high = sorted(axis.get_view_interval())
            slack = 1e-9 * (high - low)
            for tick in [*axis.get_major_ticks(), *axis.get_minor_ticks()]:
                if not low - slack <= tick.get_loc() <= high + slack:
                    undrawn |= {id(tick.label1), id(tick.label2)}
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend())]
    owner = {id(t): i for i, legend in enumerate(legends) for t in legend.get_texts()}
    owner |= {id(legend.get_title()): i for i, legend in enumerate(legends)}
    for note in fig.findobj(Annotation):  # an annotation of a point outside its axes: not drawn
        ax = note.axes
        outside = ax is not None and not ax.bbox.contains(*ax.transData.transform(note.xy))
        if note.xycoords == "data" and outside:
            undrawn.add(id(note))
    texts = [
        (t.get_text(), t.get_window_extent(renderer), owner.get(id(t)))
        for t in fig.findobj(Text)
        if t.get_visible() and t.get_text().strip() and id(t) not in undrawn
    ]
    frames = [legend.get_window_extent(renderer) for legend in legends]
    marks = []
    for ax in fig.axes:
        for line in ax.lines:
            alone = line.get_linestyle() in ("None", "", " ")
            if not alone or line.get_marker() in (None, "None", ""):
                continue
            half = line.get_markersize() * fig.dpi / 72 / 2
            for x, y in ax.transData.transform(line.get_xydata()):
                if ax.bbox.contains(x, y):  # outside, clipped away
                    marks.append(Bbox([[x - half, y - half], [x + half, y + half]]))
    return texts, frames, marks


def _overlaps(fig: matplotlib.figure.Figure) -> list[tuple[str, str]]:
    texts, frames, marks = _drawn_boxes(fig)
    shrunk = [(s, box.padded(-1.0), legend) for s, box, legend in texts]  # touching is fine
    found = []
    for i, (a, box_a, legend) in enumerate(shrunk):
        found += [(a, b) for b, box_b, _ in shrunk[i + 1 :] if box_a.overlaps(box_b)]
        found += [(a, "a marker") for mark in marks if box_a.overlaps(mark.padded(-1.0))]
        found += [
            (a, "a legend")
            for j, frame in enumerate(frames)
            if j != legend and box_a.overlaps(frame.padded(-1.0))
        ]
    return found


def test_the_overlap_check_sees_an_overlap():
    fig = matplotlib.figure.Figure()
    ax = fig.subplots()
    ax.plot([0.5], [0.5], "o", ls="")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.text(0.2, 0.8, "one")
    ax.text(0.21, 0.8, "two")
    ax.text(0.5, 0.5, "on the mark")
    ax.plot([], [], label="a line")
    ax.legend(loc="lower right")
    ax.text(0.9, 0.05, "under the legend")
    assert _overlaps(fig) == [
        ("one", "two"),
        ("on the mark", "a marker"),
        ("under the legend", "a line"),
        ("under the legend", "a legend"),
    ]


@pytest.mark.parametrize("name", [*CHECKED, SWEEP])
def test_no_text_overlaps_another_text_or_a_marker(name):
    for fig in drawn(name):
        assert _overlaps(fig) == [], figure_title(fig)


def _outside(fig: matplotlib.figure.Figure) -> list[str]:
    """The drawn texts that reach beyond the figure's edge, cut off in the saved image."""
    page = fig.bbox.padded(1.0)
    return [s for s, box, _ in _drawn_boxes(fig)[0] if not page.contains(box.x0, box.y0)
            or not page.contains(box.x1, box.y1)]  # fmt: skip


def test_the_edge_check_sees_a_cut_label():
    fig = matplotlib.figure.Figure(figsize=(3, 2), layout="constrained")
    ax = fig.subplots()
    ax.text(0.5, 0.5, "inside")
    fig.text(0.9, 0.5, "a label running off the page")
    assert _outside(fig) == ["a label running off the page"]


@pytest.mark.parametrize("name", [*CHECKED, SWEEP])
def test_no_text_is_cut_at_the_figure_edge(name):
    """A one-seed sweep.png put its last tick on the axes' edge, its label cut off."""
    for fig in drawn(name):
        assert _outside(fig) == [], figure_title(fig)


def _clipped_obstacles(fig: matplotlib.figure.Figure) -> list[tuple[float, float]]:
    """The centres of the discs drawn as obstacles (zorder 1) that an axes' edge cuts: partly
    inside its limits (a disc wholly outside is not drawn)."""
    from matplotlib.patches import Circle

    cut = []
    for ax in fig.axes:
        (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
        for patch in ax.patches:
            if not isinstance(patch, Circle) or patch.get_zorder() != 1:
                continue
            (x, y), r = patch.center, patch.radius
            inside = x0 <= x - r and x + r <= x1 and y0 <= y - r and y + r <= y1
            outside = x + r <= x0 or x - r >= x1 or y + r <= y0 or y - r >= y1
            if not (inside or outside):
                cut.append((float(x), float(y)))
    return cut


def _rectangles(ax):  # type: ignore[no-untyped-def]
    """The axis-aligned filled rectangles ``ax`` draws (axvspan's and broken_barh's bands, a
    wall along an axis), in pixels, with their colour."""
    from matplotlib.collections import PolyCollection
    from matplotlib.colors import to_hex
    from matplotlib.patches import Polygon, Rectangle

    found = []
    for patch in ax.patches:
        if isinstance(patch, Rectangle | Polygon) and patch.get_fill():
            path = patch.get_path().transformed(patch.get_transform())
            found.append((path.vertices, to_hex(patch.get_facecolor(), keep_alpha=False)))
    for collection in ax.collections:
        if not isinstance(collection, PolyCollection):
            continue
        colours = collection.get_facecolors()
        for i, path in enumerate(collection.get_paths()):
            vertices = collection.get_transform().transform(path.vertices)
            found.append((vertices, to_hex(colours[i % len(colours)], keep_alpha=False)))
    boxes = []
    for vertices, colour in found:
        xs, ys = np.unique(vertices[:, 0].round(3)), np.unique(vertices[:, 1].round(3))
        if len(xs) == 2 and len(ys) == 2:  # a rectangle along the axes
            boxes.append((xs, ys, colour))
    return boxes


def _overlapping_bands(fig: matplotlib.figure.Figure) -> list[tuple[str, str]]:
    """Pairs of colours of bands in one axes that overlap by more than a pixel: two shadings
    over each other read as a third colour."""
    fig.canvas.draw()
    found = []
    for ax in fig.axes:
        boxes = _rectangles(ax)
        for i, (xa, ya, a) in enumerate(boxes):
            for xb, yb, b in boxes[i + 1 :]:
                wide = min(xa[1], xb[1]) - max(xa[0], xb[0])
                tall = min(ya[1], yb[1]) - max(ya[0], yb[0])
                if a != b and wide > 1.0 and tall > 1.0:
                    found.append((a, b))
    return found


def _markers_on_robots(fig: matplotlib.figure.Figure) -> list[tuple[float, float]]:
    """Where a marker drawn alone (a switch) overlaps a robot drawn to scale (a disc at zorder
    4), in pixels."""
    from matplotlib.patches import Circle

    fig.canvas.draw()
    found = []
    for ax in fig.axes:
        robots = [
            (
                ax.transData.transform(p.center),
                ax.transData.transform((p.center[0] + p.radius, p.center[1]))[0]
                - ax.transData.transform(p.center)[0],
            )
            for p in ax.patches
            if isinstance(p, Circle) and p.get_zorder() == 4
        ]
        for line in ax.lines:
            if line.get_linestyle() not in ("None", "", " ") or line.get_marker() in (
                None,
                "None",
                "",
            ):
                continue
            half = line.get_markersize() * fig.dpi / 72 / 2
            for x, y in ax.transData.transform(line.get_xydata()):
                for centre, r in robots:
                    if np.hypot(x - centre[0], y - centre[1]) < r + half - 0.5:
                        found.append((float(x), float(y)))
    return found


def test_the_checks_see_a_clipped_disc_overlapping_bands_and_a_marker_on_a_robot():
    from matplotlib.patches import Circle

    fig = matplotlib.figure.Figure()
    ax = fig.subplots()
    ax.set_xlim(0, 10)
    ax.set_ylim(0, 10)
    ax.add_patch(Circle((9.8, 5.0), 0.5, zorder=1))  # cut by the right edge
    ax.add_patch(Circle((5.0, 5.0), 0.5, zorder=1))  # inside
    ax.add_patch(Circle((20.0, 5.0), 0.5, zorder=1))  # outside
    ax.axvspan(1.0, 3.0, color="#c44e52", alpha=0.15)
    ax.axvspan(2.0, 4.0, color="#4c72b0", alpha=0.15)
    ax.axvspan(6.0, 7.0, color="#4c72b0", alpha=0.15)
    ax.add_patch(Circle((2.0, 8.0), 0.3, zorder=4))  # a robot
    ax.plot([2.1, 8.0], [8.0, 8.0], "o", ls="")  # a marker on it, and one clear
    assert _clipped_obstacles(fig) == [(9.8, 5.0)]
    assert _overlapping_bands(fig) == [("#c44e52", "#4c72b0")]
    assert len(_markers_on_robots(fig)) == 1


@pytest.mark.parametrize("name", CHECKED)
def test_no_disc_is_cut_no_bands_overlap_and_no_marker_is_on_a_robot(name):
    """crossing's paths.png cut its disc in half at a panel edge, crossing_turn's clipped the
    disc's marks at 0, 5 and 25 s; obstacle_line's switch markers fell on the robots drawn at
    15 s; motion.png's "at a limit" and "reversing" bands overlapped into one purple band."""
    for fig in drawn(name):
        assert _clipped_obstacles(fig) == [], figure_title(fig)
        assert _overlapping_bands(fig) == [], figure_title(fig)
        assert _markers_on_robots(fig) == [], figure_title(fig)


SAVED_DPI = 130
"""What write_figures saves at."""
SMALLEST_PX = 14.0


def _small_texts(fig: matplotlib.figure.Figure) -> list[tuple[str, float]]:
    """Every drawn text under SMALLEST_PX pixels high as saved, with its size (px)."""
    from matplotlib.text import Text

    fig.canvas.draw()
    small = []
    for text in fig.findobj(Text):
        if not text.get_visible() or not text.get_text().strip():
            continue
        px = text.get_fontsize() * SAVED_DPI / 72
        if px < SMALLEST_PX:
            small.append((text.get_text(), px))
    return small


@pytest.mark.parametrize("name", CHECKED)
def test_every_text_is_at_least_14_px(name):
    """paths.png numbered its switches at 10.8 px and labelled its snapshots at 12.6 px."""
    for fig in drawn(name):
        assert _small_texts(fig) == [], figure_title(fig)
