"""The report's figures, as plotly figures: time series with linked time axes, status bands, sweep plots.

Every time-series figure has its panels stacked on one shared time axis, and the page links
the time axes of all of them (:mod:`vestim.report.page`); long series are drawn as their
min/max envelope (:mod:`vestim.report.decimate`).  Values are drawn in SI units (radians).
"""

from __future__ import annotations

import numpy as np

from vestim.estimators.references import OPEN_LOOP
from vestim.report.decimate import Buckets
from vestim.report.series import EXTRA_GROUPS, Series

#: Height of one stacked panel [px].
PANEL_HEIGHT = 210
#: Colour of the truth or reference trace.
TRUTH_COLOUR = "#111111"
#: Colours of the estimators, in the order they are drawn.
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f")
#: Colour of the samples whose status is "ok" in a status band; other labels take STATUS_PALETTE in turn.
STATUS_OK_COLOUR = "#d9f0d3"
STATUS_PALETTE = ("#fdae61", "#d7191c", "#abd9e9", "#2c7bb6", "#984ea3", "#ffff33", "#a65628", "#f781bf")
#: The panels of the estimates and errors figures: key -> axis title.
STATE_PANELS = {"vx": "vx [m/s]", "vy": "vy [m/s]", "sideslip": "sideslip [rad]", "yaw_rate": "yaw rate [rad/s]"}
#: Samples are "ok" when their status says so.
STATUS_OK = "ok"


def _go():
    import plotly.graph_objects as go

    return go


def _stacked(titles: list[str], title: str):
    from plotly.subplots import make_subplots

    figure = make_subplots(rows=len(titles), cols=1, shared_xaxes=True, vertical_spacing=min(0.06, 0.3 / max(1, len(titles))), subplot_titles=titles)
    figure.update_layout(
        title=title, height=90 + PANEL_HEIGHT * len(titles), template="plotly_white", hovermode="x unified",
        margin=dict(l=70, r=20, t=80, b=40), legend=dict(orientation="h", yref="container", y=0.995, yanchor="top", x=1.0, xanchor="right"),
    )  # fmt: skip
    figure.update_xaxes(title_text="time [s]", row=len(titles), col=1)
    return figure


def display_times(t: np.ndarray) -> np.ndarray:
    """Times as float32 (half the bytes) where that moves no drawn point by more than 1e-3 of the typical (median) step drawn, else as they are."""
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return t
    steps = np.diff(t)
    steps = steps[steps > 0]
    single = t.astype(np.float32)
    if steps.size and np.all(np.isfinite(t)) and np.max(np.abs(single - t)) <= 1e-3 * np.median(steps):
        return single
    return t


def _line(buckets: Buckets, t, values, name: str, colour: str, legend: bool, dash: str | None = None):
    x, y = buckets.envelope(t, values)
    return _go().Scatter(
        x=display_times(x), y=y.astype(np.float32), name=name, legendgroup=name, showlegend=legend, mode="lines",
        line=dict(color=colour, width=1.2, dash=dash), hovertemplate="%{y:.4g}",
    )  # fmt: skip


#: The bands drawn around an estimate: +- this many of its standard deviations (the 95% interval, about).
BAND_SIGMAS = 2.0
#: Opacity of a band's fill.
BAND_OPACITY = 0.18


def _band(buckets: Buckets, t, values, std, name: str, colour: str):
    """The two traces of ``values +- BAND_SIGMAS std``, filled between (each bucket's highest upper and lowest lower bound)."""
    go = _go()
    x_upper, upper = buckets.envelope(t, values + BAND_SIGMAS * std)
    x_lower, lower = buckets.envelope(t, values - BAND_SIGMAS * std)
    if buckets.decimated:  # one point per bucket: its widest bound
        x_upper, upper = x_upper[1::2], np.fmax(upper[0::2], upper[1::2])
        x_lower, lower = x_lower[0::2], np.fmin(lower[0::2], lower[1::2])
    shared = dict(legendgroup=name, showlegend=False, mode="lines", line=dict(width=0, color=colour), hoverinfo="skip")
    red, green, blue = (int(colour[index : index + 2], 16) for index in (1, 3, 5))
    fill = f"rgba({red}, {green}, {blue}, {BAND_OPACITY})"
    return (
        go.Scatter(x=display_times(x_upper), y=upper.astype(np.float32), name=f"{name} +{BAND_SIGMAS:g} sigma", **shared),
        go.Scatter(x=display_times(x_lower), y=lower.astype(np.float32), name=f"{name} -{BAND_SIGMAS:g} sigma", fill="tonexty", fillcolor=fill, **shared),
    )


def _colours(series: Series) -> dict:
    return {name: PALETTE[index % len(PALETTE)] for index, name in enumerate(series.estimators)}


def _state_of(series: Series, name: str, panel: str):
    entry = series.estimators[name]
    return entry.sideslip if panel == "sideslip" else entry.states.get(panel)


def _truth_of(series: Series, panel: str):
    return series.truth_sideslip if panel == "sideslip" else series.truth.get(panel)


def _mark(figure, series: Series) -> None:
    for t, label in series.markers:
        figure.add_vline(x=t, line=dict(color="#555555", dash="dot", width=1), annotation_text=label, annotation_position="top left")


#: Estimators whose traces do not set a panel's axis: the open-loop integral drifts far from the rest (a sensor bias
#: integrated), and where it set the axes the estimates beside it were flat lines.  Drawn, clipped; zoom out to see it whole.
AXIS_IGNORED = (OPEN_LOOP,)
#: Room above and below the traces that set an axis, as a fraction of their span.
AXIS_MARGIN = 0.05


def _fit_axis(figure, row: int, traces: list) -> None:
    """Set panel ``row``'s y-axis to the span of ``traces`` (arrays; NaN ignored), with :data:`AXIS_MARGIN`; none finite: plotly's own."""
    finite = [values[np.isfinite(values)] for values in traces]
    finite = [values for values in finite if values.size]
    if not finite:
        return
    low, high = min(float(values.min()) for values in finite), max(float(values.max()) for values in finite)
    room = AXIS_MARGIN * (high - low) if high > low else max(abs(high), 1e-3) * AXIS_MARGIN
    figure.update_yaxes(range=[low - room, high + room], row=row, col=1)


def estimates_figure(series: Series, buckets: Buckets):
    """vx, vy, sideslip and yaw rate: the truth (or reference) and every estimator that estimates each, with its +-2 sigma band where it has one."""
    panels = [p for p in STATE_PANELS if _truth_of(series, p) is not None or any(_state_of(series, n, p) is not None for n in series.estimators)]
    if not panels:
        return None
    figure = _stacked([STATE_PANELS[p] for p in panels], "estimates")
    colours, shown = _colours(series), set()
    for row, panel in enumerate(panels, start=1):
        truth = _truth_of(series, panel)
        axis = [] if truth is None else [np.asarray(truth, dtype=float)]
        if truth is not None:
            figure.add_trace(_line(buckets, series.t, truth, series.truth_label, TRUTH_COLOUR, series.truth_label not in shown), row=row, col=1)
            shown.add(series.truth_label)
        for name in series.estimators:
            values = _state_of(series, name, panel)
            if values is not None:
                std = series.estimators[name].std.get(panel)
                if std is not None:
                    for trace in _band(buckets, series.t, values, std, name, colours[name]):
                        figure.add_trace(trace, row=row, col=1)
                figure.add_trace(_line(buckets, series.t, values, name, colours[name], name not in shown), row=row, col=1)
                shown.add(name)
                if name not in AXIS_IGNORED:
                    axis.append(np.asarray(values, dtype=float))
        if any(name in AXIS_IGNORED and _state_of(series, name, panel) is not None for name in series.estimators):
            _fit_axis(figure, row, axis)
    _mark(figure, series)
    return figure


def errors_figure(series: Series, buckets: Buckets):
    """Estimate minus truth for every state and estimator (where there is a truth)."""
    rows = [(p, [n for n in series.estimators if _state_of(series, n, p) is not None]) for p in STATE_PANELS if _truth_of(series, p) is not None]
    rows = [(p, names) for p, names in rows if names]
    if not rows:
        return None
    figure = _stacked([f"error {STATE_PANELS[p]}" for p, _ in rows], f"errors (estimate - {series.truth_label})")
    colours, shown = _colours(series), set()
    for row, (panel, names) in enumerate(rows, start=1):
        truth = _truth_of(series, panel)
        axis = []
        for name in names:
            error = _state_of(series, name, panel) - truth
            figure.add_trace(_line(buckets, series.t, error, name, colours[name], name not in shown), row=row, col=1)
            shown.add(name)
            if name not in AXIS_IGNORED:
                axis.append(np.asarray(error, dtype=float))
        if any(name in AXIS_IGNORED for name in names):
            _fit_axis(figure, row, axis)
    _mark(figure, series)
    return figure


def inputs_figure(series: Series, buckets: Buckets):
    """The inputs: steering, accelerations, wheel speeds, torques, friction (whichever the data have)."""
    if not series.inputs:
        return None
    figure = _stacked(list(series.inputs), "inputs")
    for row, columns in enumerate(series.inputs.values(), start=1):
        for index, (column, values) in enumerate(columns.items()):
            figure.add_trace(_line(buckets, series.t, values, column, PALETTE[index % len(PALETTE)], True), row=row, col=1)
    _mark(figure, series)
    return figure


def extras_figure(series: Series, buckets: Buckets):
    """The friction and sensor-offset estimates, where an estimator has them."""
    groups = []
    for title, columns in EXTRA_GROUPS.items():
        traces = [(name, column) for name, entry in series.estimators.items() for column in columns if column in entry.extras]
        if traces:
            groups.append((title, traces))
    if not groups:
        return None
    figure = _stacked([title for title, _ in groups], "further estimates")
    for row, (_, traces) in enumerate(groups, start=1):
        for index, (name, column) in enumerate(traces):
            figure.add_trace(_line(buckets, series.t, series.estimators[name].extras[column], f"{name} {column}", PALETTE[index % len(PALETTE)], True), row=row, col=1)
    return figure


def status_figure(series: Series, buckets: Buckets):
    """One coloured band per estimator with a status: each bucket coloured by its worst status."""
    import pandas as pd

    names = [name for name, entry in series.estimators.items() if entry.status is not None]
    if not names:
        return None
    factorized = {name: pd.factorize(series.estimators[name].status) for name in names}
    labels = sorted({str(label) for _, uniques in factorized.values() for label in uniques} - {STATUS_OK})
    order = [STATUS_OK, *labels]
    code = {label: index for index, label in enumerate(order)}
    z = np.array([buckets.worst(np.array([code[str(u)] for u in uniques], dtype=np.int16)[codes]) for codes, uniques in factorized.values()])
    colours = [STATUS_OK_COLOUR] + [STATUS_PALETTE[i % len(STATUS_PALETTE)] for i in range(len(labels))]
    steps = len(order)
    scale = []
    for index, colour in enumerate(colours):
        scale += [[index / steps, colour], [(index + 1) / steps, colour]]
    text = np.asarray(order, dtype=object)[z]
    go = _go()
    figure = go.Figure(go.Heatmap(
        x=display_times(buckets.starts(series.t)), y=names, z=z, zmin=-0.5, zmax=steps - 0.5, colorscale=scale, text=text,
        hovertemplate="t %{x:.3f} s<br>%{y}: %{text}<extra></extra>",
        colorbar=dict(tickvals=list(range(steps)), ticktext=order, title="status"),
    ))  # fmt: skip
    figure.update_layout(
        title="status (worst in each drawn interval)", template="plotly_white", height=120 + 40 * len(names),
        margin=dict(l=70, r=20, t=60, b=40), xaxis=dict(title="time [s]"),
    )  # fmt: skip
    return figure


def time_figures(series: Series, max_points: int) -> dict:
    """Every time-series figure the data allow: figure id -> plotly figure."""
    buckets = Buckets.for_length(series.t.size, max_points)
    makers = {"estimates": estimates_figure, "errors": errors_figure, "inputs": inputs_figure, "further-estimates": extras_figure, "status": status_figure}
    figures = {key: make(series, buckets) for key, make in makers.items()}
    return {key: figure for key, figure in figures.items() if figure is not None}


def histograms_figure(runs, columns: list[str], title: str):
    """A histogram of each column of a table of runs."""
    from plotly.subplots import make_subplots

    go = _go()
    figure = make_subplots(rows=1, cols=len(columns), subplot_titles=columns)
    for col, column in enumerate(columns, start=1):
        figure.add_trace(go.Histogram(x=runs[column].to_numpy(dtype=float), name=column, showlegend=False, marker_color=PALETTE[col - 1]), row=1, col=col)
    figure.update_layout(title=title, template="plotly_white", height=360, bargap=0.05)
    return figure


def influence_figure(runs, draws: list[str], target: str, correlations: dict):
    """Each drawn quantity against ``target``: one scatter panel each, titled by its rank correlation."""
    from plotly.subplots import make_subplots

    go = _go()
    columns = min(3, len(draws))
    rows = int(np.ceil(len(draws) / columns))
    titles = [f"{name} (rank corr. {correlations[name]:+.2f})" if name in correlations else name for name in draws]
    figure = make_subplots(rows=rows, cols=columns, subplot_titles=titles)
    for index, name in enumerate(draws):
        figure.add_trace(go.Scattergl(
            x=runs[f"draw_{name}"].to_numpy(dtype=float), y=runs[target].to_numpy(dtype=float), mode="markers", name=name,
            showlegend=False, marker=dict(size=4, color=PALETTE[index % len(PALETTE)], opacity=0.6), customdata=runs["seed"].to_numpy(),
            hovertemplate=f"{name} %{{x:.4g}}<br>{target} %{{y:.4g}}<br>seed %{{customdata}}<extra></extra>",
        ), row=index // columns + 1, col=index % columns + 1)  # fmt: skip
    figure.update_layout(title=f"influence of each drawn quantity on {target}", template="plotly_white", height=80 + 280 * rows)
    return figure


def grouped_bars_figure(table, category: str, group: str, value: str, title: str, axis_title: str):
    """Bars of ``value`` per ``category``, one bar per ``group`` (e.g. recovery time per case and estimator)."""
    go = _go()
    figure = go.Figure()
    for index, (name, part) in enumerate(table.groupby(group, sort=False)):
        figure.add_trace(go.Bar(x=part[category].astype(str), y=part[value].to_numpy(dtype=float), name=str(name), marker_color=PALETTE[index % len(PALETTE)]))
    figure.update_layout(title=title, barmode="group", template="plotly_white", height=420, yaxis_title=axis_title)
    return figure


__all__ = ["errors_figure", "estimates_figure", "extras_figure", "grouped_bars_figure", "histograms_figure", "influence_figure", "inputs_figure", "status_figure", "time_figures"]
