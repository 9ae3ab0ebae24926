"""The documentation site: ``mkdocs build --strict`` passes, the API reference holds the public surface and nothing
private, the pages name no other host, and the built site works in headless Chromium.

The browser part uses conftest's ``browser`` (Debian's ``chromium`` driven by ``playwright``): it skips without them, except under ``VESTIM_REQUIRE_BROWSER=1`` (CI).
"""

from __future__ import annotations

import functools
import http.server
import importlib
import os
import re
import subprocess
import sys
import threading
import zlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The modules whose ``__all__`` the API reference must hold whole: the package, the estimators, the jobs.
DOCUMENTED_MODULES = ("vestim", "vestim.estimators", "vestim.jobs.run", "vestim.jobs.logs", "vestim.jobs.studies", "vestim.jobs.export",
                      "vestim.jobs.fleet", "vestim.jobs.examples")  # fmt: skip
#: Hosts a built page may name: none but the XML namespaces of its inline SVG icons (not links, nothing is fetched).
ALLOWED_HOSTS = {"www.w3.org"}


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    pytest.importorskip("mkdocs", reason="mkdocs is a test dependency (pip install '.[test]')")
    out = tmp_path_factory.mktemp("site") / "site"
    environment = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    result = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)], cwd=ROOT, capture_output=True,
                            text=True, env=environment)  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    return out


def _inventory(site: Path) -> list[str]:
    """The object names of the site's ``objects.inv`` (Sphinx's inventory, version 2: four text lines, then zlib)."""
    data = (site / "objects.inv").read_bytes()
    header_end = 0
    for _ in range(4):
        header_end = data.index(b"\n", header_end) + 1
    return [line.split(" ", 1)[0] for line in zlib.decompress(data[header_end:]).decode().splitlines() if line.strip()]


def test_the_build_is_strict_and_complete(site):
    for page in ("index.html", "getting-started.html", "notebook.html", "api.html", "changelog.html", "search/search_index.json"):
        assert (site / page).is_file(), page
    assert (site / "figures" / "paper-mu-estimates.png").is_file()
    notebook = (site / "notebook.html").read_text()
    assert "run_scenario" in notebook and "compare_and_write" in notebook  # the notebook's cells, rendered
    api = (site / "api.html").read_text()
    assert "<code>FrictionAdaptation</code>" in api and not re.search(r":(class|func|meth|mod|attr|data|exc):<code>", api)  # roles shown as names


def test_the_api_reference_holds_every_public_name_and_nothing_private(site):
    names = set(_inventory(site))
    missing = []
    for module_name in DOCUMENTED_MODULES:
        module = importlib.import_module(module_name)
        assert module.__all__, module_name
        for name in module.__all__:
            value = getattr(module, name)
            defined = f"{getattr(value, '__module__', module_name)}.{getattr(value, '__qualname__', name)}"  # where it is written
            if f"{module_name}.{name}" not in names and defined not in names:
                missing.append(f"{module_name}.{name}")
    assert missing == []
    private = [name for name in names if any(part.startswith("_") and not (part.startswith("__") and part.endswith("__")) for part in name.split("."))]
    assert private == []


def test_no_page_names_another_host(site):
    hosts = set()
    for page in site.rglob("*.html"):
        hosts |= set(re.findall(r"https?://([A-Za-z0-9.-]+)", page.read_text(encoding="utf-8")))
    assert hosts <= ALLOWED_HOSTS, sorted(hosts - ALLOWED_HOSTS)


# --- in a real browser ------------------------------------------------------------------------

class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture(scope="module")
def served(site):
    """The site on a local port (the search's worker fetches its index, which file:// forbids): its base URL."""
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(_QuietHandler, directory=str(site)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


@pytest.fixture
def page(browser, served):
    """A fresh page that may reach the local site only; its console errors and every other request it tried."""
    context = browser.new_context()
    errors, elsewhere = [], []
    context.route("**/*", lambda route: route.continue_() if route.request.url.startswith(served) else (elsewhere.append(route.request.url), route.abort()))
    opened = context.new_page()
    opened.on("console", lambda message: errors.append(message.text) if message.type == "error" else None)
    opened.on("pageerror", lambda error: errors.append(str(error)))
    yield opened, served, errors, elsewhere
    context.close()


def test_the_home_page_loads_with_no_error(page):
    opened, base, errors, elsewhere = page
    opened.goto(f"{base}/index.html", wait_until="networkidle")
    assert "vestim" in opened.title()
    assert opened.locator("nav").count() > 0 and opened.locator("img[src*='paper-mu-estimates']").count() == 1
    assert errors == [] and elsewhere == []


def test_the_api_page_documents_the_sliding_mode_observer(page):
    opened, base, errors, elsewhere = page
    opened.goto(f"{base}/api.html#vestim.estimators.smo.SlidingModeObserver", wait_until="networkidle")
    heading = opened.locator("[id='vestim.estimators.smo.SlidingModeObserver']")
    assert heading.count() == 1
    assert opened.locator("[id='vestim.estimators.smo.SlidingModeObserver.step']").count() == 1  # its step(), documented
    assert errors == [] and elsewhere == []


def test_a_search_finds_friction(page):
    opened, base, errors, elsewhere = page
    opened.goto(f"{base}/index.html", wait_until="networkidle")
    box = opened.locator("input.md-search__input")
    box.click()
    box.press_sequentially("friction")  # typed, as a reader would: the search runs on each key
    results = opened.locator(".md-search-result__item")
    results.first.wait_for(timeout=15_000)
    assert results.count() >= 3
    assert "friction" in results.first.inner_text().lower()
    assert any("friction.html" in (link.get_attribute("href") or "") for link in opened.locator(".md-search-result__item a").all())
    assert errors == [] and elsewhere == []
