"""Every figure a run draws, checked from the artists matplotlib drew, not by eye: each axis
that shows data is labelled with its unit (once per group of shared axes, or by its
categories), and each legend names each thing once."""

import re

import matplotlib.figure
import pytest

from formation.scenarios import load_scenario, run
from formation.scenarios.plots.figures import write_figures

UNIT = re.compile(r"\[[^\]]+\]")


def _drawn(name: str, folder, monkeypatch: pytest.MonkeyPatch) -> list[matplotlib.figure.Figure]:
    figures = []
    save = matplotlib.figure.Figure.savefig

    def kept(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        figures.append(self)
        return save(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", kept)
    write_figures(run(load_scenario(name)), folder)
    return figures


def _categorical(labels: list[str]) -> bool:
    texts = [t for t in labels if t]
    return bool(texts) and not any(re.fullmatch(r"[−\-+]?[\d.]+(e[−\-+]?\d+)?", t) for t in texts)


def _labelled(ax, which: str) -> bool:  # type: ignore[no-untyped-def]
    shared = ax.get_shared_x_axes() if which == "x" else ax.get_shared_y_axes()
    group = shared.get_siblings(ax)
    labels = [a.get_xlabel() if which == "x" else a.get_ylabel() for a in group]
    return any(UNIT.search(label) for label in labels)


@pytest.mark.parametrize("name", ["obstacle_optimal", "corridor", "formation_change"])
def test_every_axis_has_its_unit_and_every_legend_entry_is_unique(name, tmp_path, monkeypatch):
    figures = _drawn(name, tmp_path, monkeypatch)
    assert len(figures) >= 4
    for fig in figures:
        title = fig.get_suptitle()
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
