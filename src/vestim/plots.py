"""Figures: the paper's Figs 4-10 for a scenario run, and estimates against a reference."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vestim.io import atomic_path
from vestim.model import WHEELS

#: Figure size [inch] and resolution [dpi] of the written PNGs.
FIGURE_SIZE = (8.0, 6.0)
DPI = 110


#: Error panels are scaled to the errors from this time on [s] (the initial transient runs off the axis).
ERROR_AXIS_FROM = 2.0
#: Most points drawn per line; longer series are decimated for drawing (files keep every row).
MAX_POINTS = 3000


def _every(count: int) -> int:
    return max(1, count // MAX_POINTS)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(figure, path: Path) -> Path:
    with atomic_path(path) as temporary:
        figure.savefig(temporary, dpi=DPI, format="png")
    _pyplot().close(figure)
    return path


def _wheel_panels(plt, t, series, ylabel, title):
    figure, axes = plt.subplots(2, 2, figsize=FIGURE_SIZE, sharex=True, sharey=True)
    for axis, wheel in zip(axes.flat, WHEELS):
        axis.plot(t, series[wheel], lw=1.2)
        axis.set_title(wheel)
        axis.grid(True, alpha=0.3)
    for axis in axes[1]:
        axis.set_xlabel("time [s]")
    for axis in axes[:, 0]:
        axis.set_ylabel(ylabel)
    figure.suptitle(title)
    figure.tight_layout()
    return figure


def plot_simulation(result, directory) -> list[Path]:
    """Write steering, torques, friction, accelerations and estimates figures (paper Figs 4-10)."""
    plt = _pyplot()
    directory = Path(directory)
    stride = _every(result.columns["t"].size)
    c = {name: values[::stride] for name, values in result.columns.items()}
    t = c["t"]
    paths = []
    steer_deg = np.rad2deg(c["steer"])
    steering = {"fl": steer_deg, "fr": steer_deg, "rl": 0.0 * steer_deg, "rr": 0.0 * steer_deg}
    paths.append(_save(_wheel_panels(plt, t, steering, "road-wheel angle [deg]", f"{result.scenario}: steering (Fig 4)"), directory / "steering.png"))
    torques = {wheel: c[f"torque_{wheel}"] for wheel in WHEELS}
    paths.append(_save(_wheel_panels(plt, t, torques, "torque [N m]", f"{result.scenario}: wheel torques (Fig 5)"), directory / "torques.png"))
    friction = {wheel: c[f"mu_{wheel}"] for wheel in WHEELS}
    paths.append(_save(_wheel_panels(plt, t, friction, "road friction [-]", f"{result.scenario}: friction (Fig 6)"), directory / "friction.png"))

    figure, axes = plt.subplots(2, 1, figsize=FIGURE_SIZE, sharex=True)
    for axis, name, label in zip(axes, ("ax", "ay"), ("ax [m/s^2]", "ay [m/s^2]")):
        axis.plot(t, c[name], lw=1.2)
        axis.set_ylabel(label)
        axis.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    figure.suptitle(f"{result.scenario}: accelerations (Fig 7)")
    figure.tight_layout()
    paths.append(_save(figure, directory / "accelerations.png"))

    figure, axes = plt.subplots(3, 2, figsize=(11.0, 7.5), sharex=True)
    for row, (name, label) in enumerate((("vx", "vx [m/s]"), ("vy", "vy [m/s]"), ("yaw_rate", "yaw rate [rad/s]"))):
        axes[row, 0].plot(t, c[name], lw=1.6, label="truth")
        axes[row, 0].plot(t, c[f"{name}_hat"], lw=1.0, ls="--", label="SMO")
        axes[row, 0].set_ylabel(label)
        error = c[f"{name}_hat"] - c[name]
        axes[row, 1].plot(t, error, lw=1.0, color="tab:red")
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
    figure.tight_layout()
    paths.append(_save(figure, directory / "estimates.png"))
    return paths


def plot_estimates(estimate, reference=None, path=None):
    """Figure of an :class:`~vestim.estimators.base.EstimateResult`, optionally against a reference."""
    plt = _pyplot()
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
        _save(figure, Path(path))
    return figure


def plot_stability_region(region: dict, envelope, path) -> Path:
    """Where the guarantee holds: pointwise c1 over slip ratio x speed and c5 over slip angle x speed."""
    plt = _pyplot()
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Rectangle

    speeds = np.asarray(region["speeds"])
    figure, axes = plt.subplots(1, 2, figsize=(11.0, 4.6), sharey=True)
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
    figure.tight_layout()
    return _save(figure, Path(path))
