"""MkDocs hooks of the documentation site: pages whose source lives outside ``docs/``.

The CHANGELOG stays at the repository's root (where a package index and a reader of the
repository look for it) and the getting-started notebook in ``examples/`` (where a user of the
repository finds it); each is written once and added to the site here. The notebook becomes a
Markdown page (nbconvert's Markdown exporter, its figures as PNG files beside it), so that it is
searched and styled as every other page and loads nothing from elsewhere.
"""

from __future__ import annotations

import re
from pathlib import Path

import nbconvert
import nbformat
from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[1]  # this file is tools/site_hooks.py
CHANGELOG = ROOT / "CHANGELOG.md"
NOTEBOOK = ROOT / "examples" / "getting-started.ipynb"
NOTEBOOK_PAGE = "notebook.md"  # the notebook's page on the site
NOTEBOOK_FIGURES = "notebook_files"  # its figures, beside it
#: A Sphinx role in a docstring as the API page renders it, e.g. ``:class:<code>~vestim.errors.InputError</code>``.
SPHINX_ROLE = re.compile(r":(?:class|func|meth|mod|attr|data|obj|exc):<code>(~?)([\w.]+)</code>")


def notebook_markdown(path: Path) -> tuple[str, dict[str, bytes]]:
    """The notebook at ``path`` as Markdown (its stored outputs as they are) and its figures by file name."""
    notebook = nbformat.read(path, as_version=4)
    exporter = nbconvert.MarkdownExporter()
    markdown, resources = exporter.from_notebook_node(notebook, resources={"output_files_dir": NOTEBOOK_FIGURES})
    return markdown, dict(resources.get("outputs", {}))


def on_files(files, config):
    files.append(File.generated(config, "changelog.md", abs_src_path=str(CHANGELOG)))
    markdown, figures = notebook_markdown(NOTEBOOK)
    source = "examples/getting-started.ipynb"
    markdown = f"!!! note \"The notebook\"\n    This page is `{source}` as committed, with its outputs; the test suite runs it afresh.\n\n" + markdown
    files.append(File.generated(config, NOTEBOOK_PAGE, content=markdown))
    for name, data in figures.items():
        files.append(File.generated(config, name, content=data))
    return files


def on_page_markdown(markdown, page, config, files):
    # the CHANGELOG links the pages from the repository's root (docs/x.md); on the site they are x.md
    if page.file.src_uri == "changelog.md":
        return markdown.replace("](docs/", "](")
    return markdown


def _name_of_role(match: re.Match) -> str:
    shortened, target = match.groups()
    return f"<code>{target.rsplit('.', 1)[-1] if shortened else target}</code>"


def on_page_content(html, page, config, files):
    # the docstrings name objects in Sphinx's roles (:class:`~a.b.C`); show the name, as Sphinx would (C with ~, else a.b.C)
    return SPHINX_ROLE.sub(_name_of_role, html)
