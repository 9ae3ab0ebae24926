"""Figures: the paper's Figs 4-10 for a scenario run, and estimates against a reference."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from vestim.io.files import atomic_path
from vestim.layout import WHEELS

#: Figure size [inch] and resolution [dpi] of the written PNGs.
FIGURE_SIZE = (8.0, 6.0)
DPI = 110
#: zlib level of the PNGs: 1 encodes in ~3/4 of the time of the default 6, files ~13 % larger, the same pixels.
PNG_COMPRESSION = 1
#: Panel titles sit at the top of their axes (no tick labels up there): a fixed height spares
#: matplotlib the search for decorations above each axes at every draw, and draws the same.
TITLE_HEIGHT = 1.0
#: What ``Figure.subplots_adjust`` sets.
SUBPLOT_PARAMETERS = ("left", "right", "bottom", "top", "wspace", "hspace")


#: Error panels are scaled to the errors from this time on [s] (the initial transient runs off the axis).
ERROR_AXIS_FROM = 2.0
#: Most points drawn per line; longer series are decimated for drawing (files keep every row).
MAX_POINTS = 3000
#: A longer series is drawn as the minimum and the maximum of each of this many runs of rows
#: (a panel is at most ~600 pixels wide, so a run is well under a pixel column: peaks stay).
ENVELOPE_RUNS = MAX_POINTS // 2


def _envelope(t: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(t, values)`` reduced to at most ~MAX_POINTS points that draw the same line.

    Each of :data:`ENVELOPE_RUNS` runs of consecutive rows keeps its smallest and its
    largest value (at their own times, in time order), and the first and last rows are
    kept, so every peak is drawn.  A nan in a run is kept (the line breaks there).
    """
    count = values.size
    if count <= MAX_POINTS:
        return t, values
    width = -(-count // ENVELOPE_RUNS)
    runs = -(-count // width)
    padded = np.empty(runs * width)
    padded[:count] = values
    padded[count:] = values[-1]  # repeats the last row: no new extreme
    blocks = padded.reshape(runs, width)
    starts = np.arange(runs) * width
    extremes = np.concatenate(([0, count - 1], starts + np.argmin(blocks, axis=1), starts + np.argmax(blocks, axis=1)))
    indices = np.unique(np.minimum(extremes, count - 1))
    return t[indices], values[indices]


def pyplot():
    """matplotlib's pyplot; on its first import with the Agg backend (files only, no window).

    Where pyplot is imported already (a notebook, a user's script), its backend stays: vestim's
    figures are closed once written, so they are not shown twice, and the user's figures still are.
    """
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _figure(size=FIGURE_SIZE):
    """A figure drawn by Agg directly: no pyplot (its import and its figure manager cost time)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=size, dpi=DPI)  # drawn at the dpi it is saved at: one renderer, cached text
    FigureCanvasAgg(figure)
    return figure


def warm_up() -> None:
    """Import matplotlib's Agg figure and load the default font: the first figure's start-up cost.

    :func:`vestim.jobs.run.run_and_write` calls it in a thread while the simulation runs
    (compiled, without the GIL), so that the figures start at once when it ends.
    """
    figure = _figure(size=(1.0, 1.0))
    figure.text(0.5, 0.5, "0.5")
    figure.canvas.draw()


def _tight(figure) -> None:
    """``tight_layout`` once, then no layout engine: ``savefig`` would otherwise draw the whole figure
    an extra time for the engine that ``tight_layout`` leaves behind (a placeholder that does nothing)."""
    figure.tight_layout()
    figure.set_layout_engine(None)


def _write_png(figure, path: Path) -> Path:
    with atomic_path(path) as temporary:
        figure.savefig(temporary, dpi=DPI, format="png", pil_kwargs={"compress_level": PNG_COMPRESSION})
    return path


def _encode_png(pixels: np.ndarray, path: Path) -> Path:
    """Write drawn RGBA ``pixels`` to ``path`` (atomically) as ``savefig`` would: the same bytes."""
    from matplotlib.image import imsave

    with atomic_path(path) as temporary:
        imsave(temporary, pixels, format="png", origin="upper", dpi=DPI, pil_kwargs={"compress_level": PNG_COMPRESSION})
    return path


def _drawn_pixels(figure) -> np.ndarray:
    """Draw ``figure`` and return a copy of its RGBA pixels (the figure may be redrawn at once)."""
    figure.canvas.draw()
    return np.array(figure.canvas.buffer_rgba())


class _PngWriter:
    """Encodes and writes drawn figures in a thread while this one draws the next figure.

    PIL releases the GIL while it compresses, and a PNG's encoding and ``fsync`` are about a
    quarter of a figure's time.  Use as a context manager: leaving it waits for every file
    and raises the first error of any (unless an exception is already on its way).
    """

    def __init__(self):
        from concurrent.futures import ThreadPoolExecutor

        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vestim-png")
        self._pending = []

    def __enter__(self):
        return self

    def __exit__(self, exception_type, exception, traceback):
        self._pool.shutdown(wait=True)
        if exception_type is None:  # else the exception on its way is the one to report
            for pending in self._pending:
                pending.result()  # raises the first failure
        return False

    def write(self, figure, path: Path) -> Path:
        """Draw ``figure`` now and write it to ``path`` in the thread; returns ``path``."""
        return self.write_pixels(_drawn_pixels(figure), path)

    def write_pixels(self, pixels: np.ndarray, path: Path) -> Path:
        """Write drawn RGBA ``pixels`` to ``path`` in the thread; returns ``path``."""
        self._pending.append(self._pool.submit(_encode_png, pixels, path))
        return path


def save_figure(figure, path: Path) -> Path:
    """Write ``figure`` to ``path`` (PNG, atomically) and release it if pyplot holds it."""
    _write_png(figure, path)
    if figure.canvas.manager is not None:  # made by pyplot
        pyplot().close(figure)
    return path


class _WheelPanels:
    """One 2x2 figure of the four wheels, redrawn for each quantity (the axes and their ticks are built once)."""

    def __init__(self):
        self.figure = _figure()
        self.axes = self.figure.subplots(2, 2, sharex=True, sharey=True)
        self.lines = []
        for axis, wheel in zip(self.axes.flat, WHEELS):
            self.lines.extend(axis.plot([], [], lw=1.2))
            axis.set_title(wheel, y=TITLE_HEIGHT)
            axis.grid(True, alpha=0.3)
        for axis in self.axes[1]:
            axis.set_xlabel("time [s]")
        # tight_layout starts from the current layout and its result depends a little on it
        self.initial_layout = {name: getattr(self.figure.subplotpars, name) for name in SUBPLOT_PARAMETERS}

    def write(self, t, series, ylabel, title, path: Path, pngs) -> Path:
        for line, wheel in zip(self.lines, WHEELS):
            line.set_data(*_envelope(t, series[wheel]))
        for axis in self.axes.flat:
            axis.relim()
        for axis in self.axes.flat:
            axis.autoscale_view()  # shared axes: the union of the four panels
        for axis in self.axes[:, 0]:
            axis.set_ylabel(ylabel)
        self.figure.suptitle(title)
        self.figure.subplots_adjust(**self.initial_layout)  # as a new figure: the same layout as one
        _tight(self.figure)
        return pngs.write(self.figure, path)


def plot_simulation(result, directory, wheel_pixels=None) -> list[Path]:
    """Write steering, torques, friction, accelerations and estimates figures (paper Figs 4-10).

    ``wheel_pixels``: the first three already drawn by :func:`draw_wheel_figures` from the
    same columns (`vestim run` draws them while the simulation runs); written as they are.
    """
    directory = Path(directory)
    with _PngWriter() as pngs:
        if wheel_pixels is None:
            paths = _draw_wheel_figures(result.columns, result.scenario, directory, pngs)
        else:
            paths = [pngs.write_pixels(pixels, directory / name) for name, pixels in wheel_pixels.items()]
        return paths + _draw_state_figures(result, directory, pngs)


class _PixelCapture:
    """A stand-in for :class:`_PngWriter` that draws each figure and keeps its pixels (file name -> RGBA)."""

    def __init__(self):
        self.pixels = {}

    def write(self, figure, path: Path) -> Path:
        self.pixels[path.name] = _drawn_pixels(figure)
        return path


def draw_wheel_figures(columns, scenario: str) -> dict:
    """Steering, torques and friction (Figs 4-6) drawn, not written: file name -> RGBA pixels.

    Needs only the input columns (:data:`vestim.simulation.loop.INPUT_COLUMNS`); for
    :func:`plot_simulation`'s ``wheel_pixels``.
    """
    capture = _PixelCapture()
    _draw_wheel_figures(columns, scenario, Path(), capture)
    return capture.pixels


def _draw_wheel_figures(c, scenario: str, directory: Path, pngs) -> list[Path]:
    """Figs 4-6 of the input columns ``c``, each handed to ``pngs`` once drawn."""
    t = c["t"]
    paths = []
    steer_deg = np.rad2deg(c["steer"])
    panels = _WheelPanels()
    steering = {"fl": steer_deg, "fr": steer_deg, "rl": 0.0 * steer_deg, "rr": 0.0 * steer_deg}
    paths.append(panels.write(t, steering, "road-wheel angle [deg]", f"{scenario}: steering (Fig 4)", directory / "steering.png", pngs))
    # drive torque less brake torque: a brake's sign on a wheel rolling forwards (the plant reverses it on one rolling backwards)
    torques = {wheel: c[f"torque_{wheel}"] - c[f"brake_{wheel}"] if f"brake_{wheel}" in c else c[f"torque_{wheel}"] for wheel in WHEELS}
    paths.append(panels.write(t, torques, "drive - brake torque [N m]", f"{scenario}: wheel torques (Fig 5)", directory / "torques.png", pngs))
    friction = {wheel: c[f"mu_{wheel}"] for wheel in WHEELS}
    paths.append(panels.write(t, friction, "road friction [-]", f"{scenario}: friction (Fig 6)", directory / "friction.png", pngs))
    return paths


def _draw_state_figures(result, directory: Path, pngs) -> list[Path]:
    """Figs 7-10 (accelerations, the estimates and their errors), each handed to ``pngs`` once drawn."""
    c = result.columns
    t = c["t"]
    paths = []
    figure = _figure()
    axes = figure.subplots(2, 1, sharex=True)
    for axis, name, label in zip(axes, ("ax", "ay"), ("ax [m/s^2]", "ay [m/s^2]")):
        axis.plot(*_envelope(t, c[name]), lw=1.2)
        axis.set_ylabel(label)
        axis.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    figure.suptitle(f"{result.scenario}: accelerations (Fig 7)")
    _tight(figure)
    paths.append(pngs.write(figure, directory / "accelerations.png"))

    figure = _figure((11.0, 7.5))
    axes = figure.subplots(3, 2, sharex=True)
    for row, (name, label) in enumerate((("vx", "vx [m/s]"), ("vy", "vy [m/s]"), ("yaw_rate", "yaw rate [rad/s]"))):
        axes[row, 0].plot(*_envelope(t, c[name]), lw=1.6, label="truth")
        axes[row, 0].plot(*_envelope(t, c[f"{name}_hat"]), lw=1.0, ls="--", label=result.estimator.upper())
        axes[row, 0].set_ylabel(label)
        error = c[f"{name}_hat"] - c[name]
        axes[row, 1].plot(*_envelope(t, error), lw=1.0, color="tab:red")
        axes[row, 1].set_ylabel(f"error {label}")
        settled = np.abs(error[t >= ERROR_AXIS_FROM])
        if settled.size and np.isfinite(settled).all() and settled.max() > 0:
            limit = 1.2 * settled.max()
            axes[row, 1].set_ylim(-limit, limit)  # the initial transient runs off the axis
        for axis in axes[row]:
            axis.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="best")
    for axis in axes[-1]:
        axis.set_xlabel("time [s]")
    figure.suptitle(f"{result.scenario}: state estimates and errors (Figs 8-10); error axes scaled to t >= {ERROR_AXIS_FROM:g} s")
    _tight(figure)
    paths.append(pngs.write(figure, directory / "estimates.png"))
    if all(f"mu_hat_{wheel}" in c for wheel in WHEELS):
        paths.append(pngs.write(_friction_figure(result), directory / "friction_estimate.png"))
    return paths


def _friction_figure(result):
    """The road's friction and the friction the estimator used, per wheel (``friction_estimate.png``)."""
    c = result.columns
    t = c["t"]
    figure = _figure()
    axes = figure.subplots(2, 2, sharex=True, sharey=True)
    for axis, wheel in zip(axes.flat, WHEELS):
        axis.plot(*_envelope(t, c[f"mu_{wheel}"]), lw=1.6, label="road")
        axis.plot(*_envelope(t, c[f"mu_hat_{wheel}"]), lw=1.0, ls="--", label=f"{result.estimator.upper()} used")
        axis.set_title(wheel, y=TITLE_HEIGHT)
        axis.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="best")
    for axis in axes[:, 0]:
        axis.set_ylabel("friction [-]")
    for axis in axes[1]:
        axis.set_xlabel("time [s]")
    status = np.asarray(c.get("friction_status", ()), dtype=object)
    how = "estimated online" if status.size and status[0] != "known" else "told (known)"
    figure.suptitle(f"{result.scenario}: the road's friction and the friction the estimator used ({how})")
    _tight(figure)
    return figure


def plot_estimates(estimate, reference=None, path=None):
    """Figure of an :class:`~vestim.estimators.base.EstimateResult`, optionally against a reference."""
    plt = pyplot()
    figure, axes = plt.subplots(3, 1, figsize=FIGURE_SIZE, sharex=True)
    for axis, name, label in zip(axes, ("vx", "vy", "yaw_rate"), ("vx [m/s]", "vy [m/s]", "yaw rate [rad/s]")):
        if reference is not None and name in reference:
            axis.plot(reference["t"], reference[name], lw=1.6, label="reference")
        axis.plot(estimate.t, getattr(estimate, name), lw=1.0, ls="--", label=estimate.estimator)
        axis.set_ylabel(label)
        axis.grid(True, alpha=0.3)
    axes[0].legend(loc="best")
    axes[-1].set_xlabel("time [s]")
    figure.tight_layout()
    if path is not None:
        save_figure(figure, Path(path))
    return figure


def plot_stability_region(region: dict, envelope, path) -> Path:
    """Where the guarantee holds: pointwise c1 over slip ratio x speed and c5 over slip angle x speed."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Rectangle

    speeds = np.asarray(region["speeds"])
    figure = _figure((11.0, 4.6))
    axes = figure.subplots(1, 2, sharey=True)
    panels = (
        ("c1_map", "slip_ratio", "slip ratio [-]", "c1 = -dFx/dvx > 0 (eq 55)", envelope.slip_ratio, 1.0),
        ("c5_map", "slip_angle", "slip angle [deg]", "c5 = -dFy/dvy > 0 (eq 56)", envelope.slip_angle, 180.0 / np.pi),
    )
    colours = ListedColormap(["#e8a0a0", "#a8d8a8"])
    for axis, (key, coordinate, label, title, box, scale) in zip(axes, panels):
        values = np.asarray(region[key])
        x = np.asarray(region[coordinate]) * scale
        axis.pcolormesh(x, speeds, (values > 0).astype(float), cmap=colours, vmin=0, vmax=1, shading="nearest")
        contours = axis.contour(x, speeds, values / np.abs(values).max(), levels=[0.1, 0.3, 0.6], colors="k", linewidths=0.6)
        axis.clabel(contours, fmt="%.1f", fontsize=7)
        axis.add_patch(Rectangle((box[0] * scale, envelope.speed[0]), (box[1] - box[0]) * scale, envelope.speed[1] - envelope.speed[0],
                                 fill=False, lw=1.8, ls="--", ec="tab:blue", label="envelope"))
        axis.set_xlabel(label)
        axis.set_title(title, fontsize=10)
    axes[0].set_ylabel("speed [m/s]")
    axes[0].legend(loc="upper left", fontsize=8)
    figure.suptitle("Certified region (green): the force error is monotonic in the velocity error; red: beyond the tyre peak\n"
                    "contours: the constant relative to its largest value", fontsize=10)
    _tight(figure)
    return _write_png(figure, Path(path))
