"""Figures: what they show, and the PNGs written in a thread equal to those of ``savefig``."""

import dataclasses

import numpy as np
import pytest

from vestim import plots
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS


@pytest.fixture(scope="module")
def short_run():
    return run_scenario(dataclasses.replace(SCENARIOS["paper"], duration=0.05), dt=1e-4)


class _Capture:
    """A stand-in for plots._PngWriter that keeps each figure's legend texts instead of writing it."""

    def __init__(self):
        self.legends = {}

    def write(self, figure, path):
        self.legends[path.name] = [text.get_text() for axis in figure.axes if axis.get_legend() for text in axis.get_legend().get_texts()]
        return path


def test_estimates_figure_names_the_estimator_that_made_them(short_run, tmp_path):
    for estimator, label in (("smo", "SMO"), ("ekf", "EKF")):
        capture = _Capture()
        plots._draw_state_figures(dataclasses.replace(short_run, estimator=estimator), tmp_path, capture)
        assert capture.legends["estimates.png"] == ["truth", label]


def test_png_written_in_the_thread_is_the_savefig_file(tmp_path):
    figure = plots._figure()
    axes = figure.subplots(2, 1)
    axes[0].plot(np.arange(50.0), np.sin(np.arange(50.0)))
    axes[1].set_title("panel")
    plots._tight(figure)
    plots._write_png(figure, tmp_path / "savefig.png")
    with plots._PngWriter() as pngs:
        assert pngs.write(figure, tmp_path / "thread.png") == tmp_path / "thread.png"
    assert (tmp_path / "thread.png").read_bytes() == (tmp_path / "savefig.png").read_bytes()


def test_png_writer_reports_a_failed_write(tmp_path):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the figure's folder should be")
    figure = plots._figure((1.0, 1.0))
    with pytest.raises(OSError):
        with plots._PngWriter() as pngs:
            pngs.write(figure, blocker / "figure.png")


def test_simulation_figures_are_written_whole(short_run, tmp_path):
    paths = short_run.plot(tmp_path)
    assert [path.name for path in paths] == ["steering.png", "torques.png", "friction.png", "accelerations.png", "estimates.png"]
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [path.name for path in tmp_path.iterdir() if path.name.startswith(".")]  # no temporary file left
