"""What makes `vestim run` finish sooner: the writers' start-up done while the simulation runs.

The simulation runs compiled without the GIL (:mod:`vestim.simulation.loop`).  Meanwhile a
thread imports pandas and matplotlib, loads the font and draws the figures of the scenario's
inputs, which are known before the run (:func:`vestim.simulation.loop.recorded_inputs`).
Measurements and reasons: ``docs/performance.md``.
"""

from __future__ import annotations

import threading

import numpy as np

from vestim.plots import draw_wheel_figures, warm_up
from vestim.simulation.loop import recorded_inputs


class WriterHeadStart:
    """A head start for the writers of a run, in a thread started by :meth:`start`.

    Start it after the first compiled chunk: numba's cache load is Python, and a thread
    beside it would slow it down by as much as it saves.  Only a head start: a failure here
    is left to the writers themselves, which import the same modules and draw the same
    figures again, and report their errors as usual.
    """

    def __init__(self, scenario, dt: float, plots: bool):
        self._scenario = scenario
        self._dt = dt
        self._plots = plots
        self._thread = threading.Thread(target=self._run, name="vestim-warm-up", daemon=True)
        self._inputs = None
        self._pixels = None

    def start(self) -> None:
        """Start the thread (again: nothing)."""
        if self._thread.ident is None:
            self._thread.start()

    def _run(self) -> None:
        try:
            import pandas  # noqa: F401  (timeseries.csv)

            if self._plots:
                warm_up()
                inputs = recorded_inputs(self._scenario, self._dt)
                self._pixels = draw_wheel_figures(inputs, self._scenario.name)
                self._inputs = inputs
        except Exception:  # noqa: BLE001 - the writers import and draw again where their errors are reported
            pass

    def wheel_pixels(self, result):
        """Wait for the thread; the figures it drew if they show ``result``'s inputs, else None."""
        if self._thread.ident is not None:
            self._thread.join()
        if self._inputs is None or result.scenario != self._scenario.name:
            return None
        if any(not np.array_equal(result.columns[name], values) for name, values in self._inputs.items()):
            return None  # not what the run recorded (it cannot differ, but the figures must show the run)
        return self._pixels
