import numpy as np
import pytest
from matplotlib.figure import Figure
from synthetic_results import AUTONOMOUS, CHATTERING, SHARED, synthetic_trace

from pegexp.report.figures import (
    AlphaPanel,
    PathPanel,
    condition_colours,
    plot_fig7,
    plot_fig10,
    plot_fig11,
)


def test_paper_colours_red_autonomous_blue_shared_others_neither():
    colours = condition_colours(["shared", "autonomous", "unfiltered", "switched"])
    assert colours["autonomous"] == "#d62728" and colours["shared"] == "#1f77b4"
    assert len(set(colours.values())) == 4


@pytest.mark.parametrize("setting", [AUTONOMOUS, SHARED], ids=["nan_q_h", "shared"])
def test_trace_figures_return_a_figure_and_write_png_and_pdf(tmp_path, setting):
    trace = synthetic_trace(20.0, 3.0, setting, 6.0, np.random.default_rng(0))
    fig10 = plot_fig10(trace, completion_time_s=5.0, title="t", out=tmp_path / "f10")
    fig11 = plot_fig11([PathPanel("a", trace), PathPanel("b", trace)], out=tmp_path / "f11")
    assert isinstance(fig10, Figure) and isinstance(fig11, Figure)
    for name in ("f10.png", "f10.pdf", "f11.png", "f11.pdf"):
        assert (tmp_path / name).stat().st_size > 0


def test_fig7_marks_the_switch_on_time():
    trace = synthetic_trace(30.0, 0.0, CHATTERING["switched"], 12.0, np.random.default_rng(0))
    fig = plot_fig7([AlphaPanel("switched", trace["t_s"], trace["alpha"], filter_on_at_s=9.3)])
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert "filter on at t = 9.3 s" in labels
