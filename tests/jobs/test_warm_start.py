"""The workflows behind the CLI: the writers' head start of `vestim run`."""

import dataclasses

import numpy as np

from vestim.jobs.warm_start import WriterHeadStart
from vestim.plots import draw_wheel_figures, plot_simulation
from vestim.simulation.loop import recorded_inputs, run_scenario
from vestim.simulation.scenarios import SCENARIOS

SHORT = dataclasses.replace(SCENARIOS["paper"], duration=0.5)


def test_figures_drawn_during_the_run_are_those_drawn_after_it(tmp_path):
    run = run_scenario(SHORT, dt=1e-4)
    pixels = draw_wheel_figures(recorded_inputs(SHORT, 1e-4), SHORT.name)
    after = plot_simulation(run, tmp_path / "after")
    during = plot_simulation(run, tmp_path / "during", pixels)
    assert [path.name for path in during] == [path.name for path in after]
    for first, second in zip(after, during):
        assert first.read_bytes() == second.read_bytes(), first.name


def test_warm_up_gives_its_figures_only_for_the_inputs_of_the_run():
    warm_up = WriterHeadStart(SHORT, 1e-4, plots=True)
    warm_up.start()
    run = run_scenario(SHORT, dt=1e-4)
    assert set(warm_up.wheel_pixels(run)) == {"steering.png", "torques.png", "friction.png"}
    columns = dict(run.columns, steer=run.columns["steer"] + 1e-9)
    assert warm_up.wheel_pixels(dataclasses.replace(run, columns=columns)) is None  # other inputs: drawn again from the run
    assert WriterHeadStart(SHORT, 1e-4, plots=False).wheel_pixels(run) is None  # never started, no figures


def test_warm_up_that_fails_leaves_the_figures_to_the_writers():
    broken = dataclasses.replace(SHORT, duration=float("nan"))  # recorded_inputs raises inside the thread
    warm_up = WriterHeadStart(broken, 1e-4, plots=True)
    warm_up.start()
    run = run_scenario(SHORT, dt=1e-4)
    assert warm_up.wheel_pixels(run) is None
    assert np.isfinite(run.columns["vx"]).all()
