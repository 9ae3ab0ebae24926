"""`vestim examples`: the example files the package ships, copied into a folder of the user's.

The vehicle files, column maps, scenario file and CAN example (a DBC and a drive recorded as
its bus would) of the repository's ``examples/`` folder are
installed with the package (as ``vestim.examples``), so that the commands of the docs work from
a wheel as from a checkout once they are copied out.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from vestim.errors import InputError, shown
from vestim.io.files import write_bytes

#: The kinds of example file, each a folder of ``vestim.examples``.
EXAMPLE_FOLDERS = ("vehicles", "columns", "scenarios", "can")
#: The example files' suffixes (TOML files, the CAN database, the CAN log).
EXAMPLE_SUFFIXES = (".toml", ".dbc", ".blf")


def shipped_examples() -> dict[str, bytes]:
    """Every example file the package ships: relative path (``vehicles/stanford_base.toml``) -> its bytes."""
    root = resources.files("vestim.examples")
    examples = {}
    for folder in EXAMPLE_FOLDERS:
        for entry in sorted(root.joinpath(folder).iterdir(), key=lambda item: item.name):
            if entry.name.endswith(EXAMPLE_SUFFIXES):
                examples[f"{folder}/{entry.name}"] = entry.read_bytes()
    return examples


def copy_examples(out_dir: str | Path) -> list[Path]:
    """Write the shipped example files into ``out_dir`` (``out_dir/vehicles/...``); the paths written.

    Raises
    ------
    InputError
        If ``out_dir`` is a file, or any of the files exists already: nothing is written then
        (nothing of the user's is replaced).
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{shown(out_dir)}: is a file, not a folder")
    examples = shipped_examples()
    present = [relative for relative in examples if (out_dir / relative).exists()]
    if present:
        raise InputError(f"{shown(out_dir / present[0])}: exists already (and {len(present) - 1} more); nothing written")
    return [write_bytes(out_dir / relative, data) for relative, data in examples.items()]


__all__ = ["copy_examples", "shipped_examples"]
