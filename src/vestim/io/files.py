"""Output files written atomically: a temporary file in the same folder, then a rename.

A reader (or a killed run) sees either the complete previous file or the complete new
one, never a partial file.
"""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import ExitStack, contextmanager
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


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as temporary:
        temporary.write_bytes(data)
    return Path(path)


def write_json(path: str | Path, data) -> Path:
    """Write ``data`` as indented JSON to ``path`` atomically."""
    return write_text(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


def write_table(path: str | Path, frame) -> Path:
    """Write a DataFrame or pyarrow Table to ``path`` atomically: Parquet for ``.parquet``, else CSV.

    Floats are written in their shortest round-trip form (pyarrow), so a CSV reads back exactly.
    """
    with table_writer(path) as writer:
        writer.write(frame)
    return Path(path)


class TableWriter:
    """Writes a table to one file in parts (:meth:`write`), each part a DataFrame or pyarrow Table with the same columns.

    Made by :func:`table_writer`, which creates the file (and its folder) with the first part
    and renames it into place when every part is written.  Parquet: a row group or more per
    part; CSV: the header once, then the rows.  ``text_labels``: Parquet's text-label
    (dictionary) columns are written as plain strings, for a table of many parts (pyarrow's
    writer keeps 4 bytes per row of a dictionary column until it closes).
    """

    def __init__(self, open_temporary, parquet: bool, text_labels: bool = False):
        self._open_temporary, self._parquet, self._text_labels = open_temporary, parquet, text_labels
        self._sink = self._writer = None

    @property
    def started(self) -> bool:
        """Whether a part has been written (the temporary file exists)."""
        return self._writer is not None or self._sink is not None

    def write(self, frame) -> None:
        import pyarrow as pa
        import pyarrow.csv
        import pyarrow.parquet

        table = frame if isinstance(frame, pa.Table) else pa.Table.from_pandas(frame, preserve_index=False)
        if self._parquet:
            labels = pa.string() if self._text_labels else pa.dictionary(pa.int32(), pa.string())  # one type for every part: one schema
            fields = [pa.field(f.name, labels if pa.types.is_dictionary(f.type) else f.type) for f in table.schema]
            table = table.cast(pa.schema(fields, metadata=table.schema.metadata))
            if self._writer is None:
                self._writer = pyarrow.parquet.ParquetWriter(self._open_temporary(), table.schema)
            self._writer.write_table(table)
        else:  # CSV has no dictionary type: write the text
            table = pa.table({name: (column.cast(pa.string()) if pa.types.is_dictionary(column.type) else column) for name, column in zip(table.column_names, table.columns)})
            if self._sink is None:
                self._sink = open(self._open_temporary(), "wb")
                self._sink.write((",".join(table.column_names) + "\n").encode("utf-8"))
            pyarrow.csv.write_csv(table, self._sink, pyarrow.csv.WriteOptions(include_header=False, quoting_style="none"))

    def close(self) -> None:
        for handle in (self._writer, self._sink):
            if handle is not None:
                handle.close()


@contextmanager
def table_writer(path: str | Path, text_labels: bool = False):
    """A :class:`TableWriter` onto ``path``, written atomically: the file appears whole when the block ends, or not at all.

    Nothing is created before the first part is written, so a block that fails before it leaves
    no file and no new folder; a block that writes no part is an error.
    """
    path = Path(path)
    with ExitStack() as opened:
        writer = TableWriter(lambda: opened.enter_context(atomic_path(path)), path.suffix.lower() == ".parquet", text_labels)
        try:
            yield writer
        finally:
            writer.close()
        if not writer.started:
            raise ValueError(f"{path}: no part of the table was written")
