"""Output files written atomically: a temporary file in the same folder, then a rename.

A reader (or a killed run) sees either the complete previous file or the complete new
one, never a partial file.
"""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

#: Mode of written files before the umask (as open() would create them).
_FILE_MODE = 0o666


def current_umask() -> int:
    """The process's file mode creation mask (read without changing it for longer than a call)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path next to ``path``; on success it is renamed onto ``path``.

    On an exception the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(handle)
    os.chmod(temporary, _FILE_MODE & ~current_umask())  # mkstemp makes 0600; give the usual mode
    try:
        yield Path(temporary)
        with open(temporary, "rb+") as written:
            os.fsync(written.fileno())
        os.replace(temporary, path)
    except BaseException:
        try:
            os.unlink(temporary)
        except FileNotFoundError:
            pass
        raise


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as temporary:
        temporary.write_text(text, encoding="utf-8")
    return Path(path)


def write_json(path: str | Path, data) -> Path:
    """Write ``data`` as indented JSON to ``path`` atomically."""
    return write_text(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


def write_table(path: str | Path, frame) -> Path:
    """Write a DataFrame or pyarrow Table to ``path`` atomically: Parquet for ``.parquet``, else CSV.

    Floats are written in their shortest round-trip form (pyarrow), so a CSV reads back exactly.
    """
    import pyarrow as pa
    import pyarrow.csv
    import pyarrow.parquet

    path = Path(path)
    table = frame if isinstance(frame, pa.Table) else pa.Table.from_pandas(frame, preserve_index=False)
    if path.suffix.lower() != ".parquet":  # CSV has no dictionary type: write the text
        table = pa.table({name: (column.cast(pa.string()) if pa.types.is_dictionary(column.type) else column) for name, column in zip(table.column_names, table.columns)})
    with atomic_path(path) as temporary:
        if path.suffix.lower() == ".parquet":
            pyarrow.parquet.write_table(table, temporary)
        else:
            with open(temporary, "wb") as sink:
                sink.write((",".join(table.column_names) + "\n").encode("utf-8"))
                pyarrow.csv.write_csv(table, sink, pyarrow.csv.WriteOptions(include_header=False, quoting_style="none"))
    return path
