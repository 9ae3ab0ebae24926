"""One self-contained HTML page: a header, tables, plotly figures, and the script that links their time axes.

plotly.js is embedded whole (from the installed plotly package), each figure's data sits in a
``<script type="application/json">`` block, and nothing is fetched at view time: the page
opens from ``file://`` with no network.  Once every figure is drawn the page sets
``data-ready="1"`` on its body (``"error"`` if a figure failed).
"""

from __future__ import annotations

import html
import json
from dataclasses import dataclass, field

#: Options of every figure (plotly.js config).
FIGURE_CONFIG = {"responsive": True, "displaylogo": False, "scrollZoom": False}

_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 0 auto; max-width: 1400px; padding: 0 1.5rem 3rem; color: #1b1b1b; }
h1 { font-size: 1.5rem; margin: 1.2rem 0 0.4rem; } h2 { font-size: 1.2rem; margin: 2rem 0 0.5rem; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; font-size: 0.85rem; margin: 0.5rem 0; }
th, td { border: 1px solid #d0d0d0; padding: 0.2rem 0.5rem; text-align: right; } th { background: #f2f2f2; }
td:first-child, th:first-child { text-align: left; }
table.meta td { text-align: left; } code, pre { font-family: ui-monospace, Menlo, Consolas, monospace; font-size: 0.8rem; }
pre { background: #f6f6f6; padding: 0.6rem; overflow-x: auto; } p.note { color: #555; font-size: 0.85rem; }
.figure { margin: 0.5rem 0 1rem; }
"""

_SCRIPT = """
(function () {
  "use strict";
  function near(a, b) {
    if (a === "auto" || b === "auto") { return a === b; }
    var scale = Math.max(1e-12, Math.abs(a[1] - a[0]));
    return Math.abs(a[0] - b[0]) <= 1e-9 * scale && Math.abs(a[1] - b[1]) <= 1e-9 * scale;
  }
  function timeRange(figure, event) {
    var keys = Object.keys(event).filter(function (key) { return /^xaxis[0-9]*\\./.test(key); });
    if (!keys.length) { return null; }
    if (keys.some(function (key) { return /autorange$/.test(key) && event[key]; })) { return "auto"; }
    var range = figure._fullLayout.xaxis.range;
    return [Number(range[0]), Number(range[1])];
  }
  function link(figures) {
    var current = "auto";
    figures.forEach(function (figure) {
      figure.on("plotly_relayout", function (event) {
        var range = timeRange(figure, event);
        if (range === null || near(range, current)) { return; }
        current = range;
        var update = range === "auto" ? {"xaxis.autorange": true} : {"xaxis.range": range.slice()};
        figures.forEach(function (other) { if (other !== figure) { Plotly.relayout(other, update); } });
      });
    });
  }
  var holders = Array.prototype.slice.call(document.querySelectorAll("div[data-figure]"));
  var drawn = holders.map(function (holder) {
    var spec = JSON.parse(document.getElementById(holder.getAttribute("data-figure") + "-data").textContent);
    return Plotly.newPlot(holder, spec.data, spec.layout, %(config)s);
  });
  Promise.all(drawn).then(function () {
    link(holders.filter(function (holder) { return holder.getAttribute("data-time") === "1"; }));
    document.body.setAttribute("data-ready", "1");
  }, function (error) {
    document.body.setAttribute("data-ready", "error");
    throw error;
  });
})();
"""


@dataclass(frozen=True)
class Figure:
    """A plotly figure on the page; ``time``: its x axis is the time, linked with the others'."""

    key: str  # the element id: letters, digits, '-'
    figure: object  # plotly.graph_objects.Figure
    time: bool = False


@dataclass(frozen=True)
class Section:
    """A heading, then any of: notes (plain text), tables (HTML), figures."""

    heading: str
    notes: tuple = ()
    tables: tuple = ()  # HTML strings (see table_html)
    figures: tuple = ()  # Figure
    preformatted: tuple = ()  # plain text shown as is


@dataclass(frozen=True)
class Page:
    title: str
    header: dict  # label -> value (plain text), shown as the meta table
    sections: tuple = ()
    vehicle_toml: str | None = None
    notes: tuple = field(default_factory=tuple)


def table_html(frame, float_format: str = "{:.4g}") -> str:
    """A DataFrame as an HTML table: no index, floats in ``float_format``, blank for NaN/None."""
    import numpy as np

    def cell(value):
        if value is None or (isinstance(value, float) and not np.isfinite(value)):
            return ""
        if isinstance(value, (float, np.floating)):
            return float_format.format(value)
        return str(value)

    head = "".join(f"<th>{html.escape(str(column))}</th>" for column in frame.columns)
    rows = "".join("<tr>" + "".join(f"<td>{html.escape(cell(value))}</td>" for value in row) + "</tr>" for row in frame.itertuples(index=False))
    return f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>"


def _json_for_script(text: str) -> str:
    """JSON that cannot end its <script> element early."""
    return text.replace("</", "<\\/").replace("<!--", "<\\!--")


def _figure_html(figure: Figure) -> str:
    import plotly.io

    data = plotly.io.to_json(figure.figure, validate=False, pretty=False)
    return (
        f'<div class="figure" id="{figure.key}" data-figure="{figure.key}" data-time="{1 if figure.time else 0}"></div>\n'
        f'<script type="application/json" id="{figure.key}-data">{_json_for_script(data)}</script>\n'
    )


def render(page: Page) -> str:
    """The page as one HTML document, plotly.js included."""
    from plotly.offline import get_plotlyjs

    keys = [figure.key for section in page.sections for figure in section.figures]
    if len(set(keys)) != len(keys):
        raise ValueError(f"figure keys must be unique: {keys}")
    parts = [
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n",
        f"<title>{html.escape(page.title)}</title>\n<meta name=\"generator\" content=\"vestim\">\n<style>{_STYLE}</style>\n",
        f"<script>{get_plotlyjs()}</script>\n</head>\n<body>\n<h1>{html.escape(page.title)}</h1>\n<table class=\"meta\">",
    ]
    parts += [f"<tr><th>{html.escape(label)}</th><td>{html.escape(str(value))}</td></tr>" for label, value in page.header.items()]
    parts.append("</table>\n")
    if page.vehicle_toml:
        parts.append(f"<details><summary>vehicle file values</summary><pre>{html.escape(page.vehicle_toml)}</pre></details>\n")
    parts += [f'<p class="note">{html.escape(note)}</p>\n' for note in page.notes]
    for section in page.sections:
        parts.append(f"<h2>{html.escape(section.heading)}</h2>\n")
        parts += [f'<p class="note">{html.escape(note)}</p>\n' for note in section.notes]
        parts += list(section.tables)
        parts += [f"<pre>{html.escape(text)}</pre>\n" for text in section.preformatted]
        parts += [_figure_html(figure) for figure in section.figures]
    parts.append(f"<script>{_SCRIPT % {'config': json.dumps(FIGURE_CONFIG)}}</script>\n</body>\n</html>\n")
    return "".join(parts)


__all__ = ["FIGURE_CONFIG", "Figure", "Page", "Section", "render", "table_html"]
