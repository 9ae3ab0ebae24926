"""No dead reference: every ``vestim.x.y`` named in a docstring, a comment, the docs or the README exists."""

import importlib
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: A dotted name of the package (not part of a path, a file name or a longer name).
DOTTED = re.compile(r"(?<![\w/.-])vestim(?:\.[A-Za-z_][A-Za-z0-9_]*)+")


def _resolves(dotted: str) -> bool:
    """The longest importable module prefix of ``dotted``, then attributes for the rest."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            found = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attribute in parts[cut:]:
            if not hasattr(found, attribute):
                return False
            found = getattr(found, attribute)
        return True
    return False


def test_every_named_vestim_object_exists():
    files = [*ROOT.glob("src/**/*.py"), *ROOT.glob("docs/*.md"), ROOT / "README.md", *ROOT.glob("benchmarks/*.py")]  # the changelog names old paths on purpose
    dead = sorted(
        f"{path.relative_to(ROOT)}: {name}"
        for path in files
        for name in {match.group(0).rstrip(".") for match in DOTTED.finditer(path.read_text(encoding="utf-8"))}
        if not _resolves(name)
    )
    assert dead == []
