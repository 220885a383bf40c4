"""egoego_lib.viz.overview: the pipeline figure of notebook 00 (the paper's Fig. 2 with notebook tags)."""

from __future__ import annotations

from matplotlib.backends.backend_agg import FigureCanvasAgg

from egoego_lib.viz.overview import PIPELINE_ARROWS, PIPELINE_BOXES, pipeline_figure


def test_every_arrow_joins_two_boxes():
    keys = {b.key for b in PIPELINE_BOXES}
    assert len(keys) == len(PIPELINE_BOXES)
    assert all(a.src in keys and a.dst in keys for a in PIPELINE_ARROWS)


def test_the_figure_tags_each_box_with_its_notebook():
    fig = pipeline_figure()
    FigureCanvasAgg(fig).draw()
    texts = [t.get_text() for t in fig.axes[0].texts]
    for b in PIPELINE_BOXES:
        assert b.text in texts
        if b.notebook is not None:
            assert b.notebook in texts
    assert {"10", "20", "30", "40", "50", "55", "60", "70"} <= set(texts)
