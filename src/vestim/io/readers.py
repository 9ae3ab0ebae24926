"""Raw tables from log files: CSV, Parquet, MF4/MDF, folders of one-column signal files, CAN logs, ROS 2 bags and MCAP.

A reader returns the source columns it was asked for, unconverted, as a :class:`RawTable`
(CAN, ROS 2 and MCAP: each signal with its own timestamps, :attr:`RawTable.series`);
:func:`vestim.io.logs.read_log` maps them to our schema.  Every problem is an
:class:`~vestim.errors.InputError` with a one-line message that names the file (and, from
:func:`numeric`, the column and the row).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from vestim.errors import InputError, shown
from vestim.io.can import CAN_SUFFIXES
from vestim.io.ros import MCAP_SUFFIXES, is_bag

#: Bytes per block when streaming a CSV file: small blocks keep the reader's buffers (parsed ahead on
#: several threads) small beside the columns; on the 1 h log 2 MB blocks peak at 700 MiB, 16 MB at 1,050
#: MiB, and read as fast (benchmarks/large_log.py).  The header must fit in a block (a longer one is refused).
CSV_BLOCK_BYTES = 2 << 20
#: Bytes a Parquet file is read in, a part at a time (:func:`iter_table`).
PARQUET_BUFFER_BYTES = 1 << 20
#: The signal files that make a folder one log (the signal-folder format).
SIGNAL_SUFFIX = ".txt"


@dataclass(frozen=True)
class RawTable:
    """The wanted source columns of a log file, as the file has them."""

    #: Source column name -> values: a float64 ndarray, or a pyarrow array still to be parsed
    #: by :func:`numeric` (text, or a column whose type is not a number).
    columns: dict
    #: Every column (or channel, or signal file) name in the file, wanted or not.
    names: list
    #: MDF: the time base (master channel) [s] the channels were resampled onto; else None.
    time: np.ndarray | None = None
    #: CSV: why the fast reader failed although every column may still parse as numbers;
    #: raised (as "not a readable CSV table") only after :func:`numeric` named no bad row.
    deferred_error: str | None = None
    #: The file's row (0 = the first data row) of these columns' first value: a part of a file (:func:`iter_table`).
    first_row: int = 0
    #: CAN, ROS 2, MCAP: source name -> (times [s], values), each signal at its own times (:attr:`columns` is empty);
    #: :func:`vestim.io.signals.align` puts them on one time base.  None: a table.
    series: dict | None = None
    #: CAN: source name -> the unit its database gives (used where the column map gives none).
    units: dict | None = None


def read_table(path: Path, wanted: set[str], settings=None) -> RawTable:
    """The columns named in ``wanted`` of a log (by its suffix, :data:`LOG_FORMATS`; a folder of ``.txt`` signals, a ROS 2 bag).

    ``settings`` is the column map's :class:`~vestim.io.columns.LogSettings` (a CAN log's database).
    """
    if is_bag(path):
        return _read_ros(path, wanted, settings)
    return _read_folder(path, wanted) if path.is_dir() else log_format(path).read(path, wanted, settings)


def has_own_times(path: Path) -> bool:
    """Whether a log's signals come each at its own times (CAN, ROS 2, MCAP): they are aligned, and the log is read whole."""
    return is_bag(path) or (not path.is_dir() and log_format(path).own_times)


def iter_table(path: Path, wanted: set[str], rows: int) -> Iterator[RawTable]:
    """The columns of :func:`read_table` in consecutive parts of about ``rows`` rows each (:attr:`RawTable.first_row`).

    CSV and Parquet files are read a part at a time, so the memory is a part's, whatever the
    file's length; MF4/MDF files and folders of signals are read whole, then cut.  A file
    without data rows gives one empty part.
    """
    found = None if path.is_dir() else log_format(path)  # a log with signals at their own times is not read in parts (has_own_times)
    if found is not None and found.parts is not None:
        yield from _exactly(found.parts(path, wanted, rows), rows)
    else:
        yield from _cut(read_table(path, wanted), rows)


def _exactly(parts: Iterator[RawTable], rows: int) -> Iterator[RawTable]:
    """Consecutive parts re-cut to exactly ``rows`` rows each (the last may be shorter): the parts end where the rows do, whatever the file's blocks.

    A CSV part read as text (the fast reader failed: the file is refused further on, by
    :func:`numeric` or its deferred error) is not joined to numbers before it: the rows
    before it go out as they are.
    """
    pending, yielded = None, False
    for part in parts:
        if pending is not None and _is_text(pending) != _is_text(part):
            yield pending
            pending, yielded = None, True
        pending = part if pending is None else _joined_parts(pending, part)
        while _row_count(pending) >= rows:
            head, pending = _split(pending, rows)
            yield head
            yielded = True
    if pending is not None and (_row_count(pending) or not yielded or pending.deferred_error is not None):
        yield pending  # the rest; at least one part; and a deferred error is never dropped


def _is_text(table: RawTable) -> bool:
    return any(not isinstance(values, np.ndarray) for values in table.columns.values())


def _row_count(table: RawTable) -> int:
    return max([len(values) for values in table.columns.values()], default=0)


def _joined_parts(first: RawTable, second: RawTable) -> RawTable:
    """Two consecutive parts of the same kind as one (the second's deferred error kept)."""
    import pyarrow as pa

    def join(a, b):
        return np.concatenate([a, b]) if isinstance(a, np.ndarray) else pa.chunked_array([*_chunks(a), *_chunks(b)])

    columns = {name: join(values, second.columns[name]) for name, values in first.columns.items()}
    time = None if first.time is None else np.concatenate([first.time, second.time])
    return replace(first, columns=columns, time=time, deferred_error=second.deferred_error)


def _chunks(values):
    return values.chunks if hasattr(values, "chunks") else [values]


def _split(table: RawTable, rows: int) -> tuple[RawTable, RawTable]:
    """The first ``rows`` rows of a part, and the rest (a deferred error goes with the last rows: it is raised after they are read)."""
    head = {name: values[:rows] for name, values in table.columns.items()}
    tail = {name: values[rows:] for name, values in table.columns.items()}
    times = (None, None) if table.time is None else (table.time[:rows], table.time[rows:])
    rest = replace(table, columns=tail, time=times[1], first_row=table.first_row + rows)
    return replace(table, columns=head, time=times[0], deferred_error=None if _row_count(rest) else table.deferred_error), rest


def _cut(table: RawTable, rows: int, start: int = 0) -> Iterator[RawTable]:
    """``table`` from its row ``start`` on, in parts of ``rows`` rows (at least one part)."""
    for first in range(start, max(_row_count(table), start + 1), rows):
        part = {name: values[first : first + rows] for name, values in table.columns.items()}
        time = None if table.time is None else table.time[first : first + rows]
        yield replace(table, columns=part, time=time, first_row=table.first_row + first)


def _open_csv(path: Path, present: list[str]):
    """A pyarrow record-batch reader of a CSV file's columns ``present``, as float64, in blocks of :data:`CSV_BLOCK_BYTES`."""
    import pyarrow as pa
    import pyarrow.csv

    return pyarrow.csv.open_csv(
        path,
        # one thread: parsing ahead on several made the peak memory vary from run to run by a third
        read_options=pyarrow.csv.ReadOptions(block_size=CSV_BLOCK_BYTES, use_threads=False),
        convert_options=pyarrow.csv.ConvertOptions(include_columns=present, column_types={name: pa.float64() for name in present}),
    )


def _csv_text(path: Path, present: list[str], names: list[str], first_error: str) -> RawTable:
    """A CSV file's columns as text, for :func:`numeric` to name the row that is not a number (the fast reader failed with ``first_error``)."""
    import pyarrow as pa
    import pyarrow.csv

    try:
        table = pyarrow.csv.read_csv(
            path, read_options=pyarrow.csv.ReadOptions(block_size=CSV_BLOCK_BYTES),
            convert_options=pyarrow.csv.ConvertOptions(include_columns=present, column_types={name: pa.string() for name in present}),
        )
    except pa.ArrowException as error:
        raise InputError(f"{shown(path)}: not a readable CSV table ({_first_line(error)})") from None
    return RawTable(columns={name: table.column(name) for name in table.column_names}, names=names, deferred_error=first_error)


def _iter_csv(path: Path, wanted: set[str], rows: int) -> Iterator[RawTable]:
    import pyarrow as pa

    names = _csv_header(path)
    present = [name for name in names if name in wanted]
    first, pending, count = 0, [], 0
    try:
        for batch in _open_csv(path, present):
            pending.append(batch)
            count += batch.num_rows
            if count >= rows:
                yield RawTable(columns=_batch_columns(pending, present), names=names, first_row=first)
                first, pending, count = first + count, [], 0
                release_arrow_memory()  # the parsed blocks' memory, which the allocator would otherwise keep a while
        if pending or first == 0:
            yield RawTable(columns=_batch_columns(pending, present), names=names, first_row=first)
        return
    except pa.ArrowException as error:
        first_error = _first_line(error)
    yield _split(_csv_text(path, present, names, first_error), first)[1]  # the rest of the file, as text (_exactly cuts it)


def _batch_columns(batches: list, present: list[str]) -> dict:
    """The float64 columns of consecutive record batches."""
    return {name: np.concatenate([batch.column(name).to_numpy(zero_copy_only=False) for batch in batches]) if batches else np.empty(0) for name in present}


def _iter_parquet(path: Path, wanted: set[str], rows: int) -> Iterator[RawTable]:
    import pyarrow as pa
    import pyarrow.parquet

    try:
        # no pre-buffering: it keeps every column chunk read until the file is closed (the memory grew with the file);
        # a buffered stream reads a column chunk a MB at a time
        parquet = pyarrow.parquet.ParquetFile(path, pre_buffer=False, buffer_size=PARQUET_BUFFER_BYTES)
        names = parquet.schema_arrow.names
        _refuse_duplicates(path, names)
        present = [name for name in names if name in wanted]
        first = 0
        for batch in parquet.iter_batches(batch_size=rows, columns=present, use_threads=False) if present else ():  # one thread: as CSV
            yield RawTable(columns={name: _parquet_values(batch.column(name)) for name in present}, names=names, first_row=first)
            first += batch.num_rows
        if first == 0:
            yield RawTable(columns={name: np.empty(0) for name in present}, names=names)
    except (pa.ArrowException, OSError) as error:
        raise InputError(f"{shown(path)}: not a readable Parquet file ({_first_line(error)})") from None


def _parquet_values(column):
    """A Parquet column as float64 if its type is a number (may be read-only: columns are not modified), else as it is, for :func:`numeric`."""
    import pyarrow as pa

    if pa.types.is_integer(column.type) or pa.types.is_floating(column.type) or pa.types.is_null(column.type):
        return column.to_numpy(zero_copy_only=False).astype(float, copy=False)
    return column


def _refuse_duplicates(path: Path, names: list, where: str = "") -> None:
    """A one-line error naming the first column (in sorted order) that ``names`` holds more than once."""
    duplicated = sorted({name for name in names if names.count(name) > 1})
    if duplicated:
        raise InputError(f"{shown(path)}: column '{shown(duplicated[0])}' appears more than once{where}")


def _first_line(error: BaseException) -> str:
    return (str(error).splitlines() or [type(error).__name__])[0]


def _csv_header(path: Path) -> list[str]:
    """The column names of a CSV file's first line; refuses empty, non-UTF-8 and duplicated headers."""
    import csv

    try:
        with open(path, "rb") as handle:  # the whole first line, however long (up to the block a row must fit in)
            head = handle.readline(CSV_BLOCK_BYTES + 1)
            empty = not head.strip() and not handle.read(1 << 12).strip()
    except OSError as error:
        raise InputError(f"{shown(path)}: cannot read ({error.strerror})") from None
    if empty:
        raise InputError(f"{shown(path)}: empty file")
    if len(head) > CSV_BLOCK_BYTES:
        raise InputError(f"{shown(path)}: the header (line 1) is longer than {CSV_BLOCK_BYTES >> 20} MiB, the most a CSV row may be")
    try:
        header = head.splitlines()[0].decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{shown(path)}: not a UTF-8 text file") from None
    try:
        names = next(csv.reader([header]))
    except (csv.Error, StopIteration):
        names = []
    _refuse_duplicates(path, names, " in the header")
    return names


def _read_csv(path: Path, wanted: set[str], settings=None) -> RawTable:
    import pyarrow as pa

    names = _csv_header(path)
    present = [name for name in names if name in wanted]
    try:  # fast path: stream record batches straight into float64 arrays, one column at a time
        return RawTable(columns=_csv_columns(_open_csv(path, present), present, path.stat().st_size), names=names)
    except pa.ArrowException as error:
        first_error = _first_line(error)
    return _csv_text(path, present, names, first_error)  # a value is not a number (or the table is broken): numeric() names the row


def _csv_columns(reader, present: list[str], file_bytes: int) -> dict:
    """The float64 columns of a CSV record-batch reader, each batch copied into arrays sized from the file's length.

    The first block gives the rows per byte; the arrays grow (doubling) if the estimate falls
    short.  Each batch is released as soon as it is copied, so the peak memory is the columns
    themselves and a few blocks, not the blocks and the columns joined from them.
    """
    buffers, filled = {}, 0
    for batch in reader:
        rows = batch.num_rows
        if not buffers:
            capacity = max(rows, int(1.05 * rows * file_bytes / CSV_BLOCK_BYTES) + 1)
            buffers = {name: np.empty(capacity) for name in present}
        if filled + rows > capacity:
            capacity = max(2 * capacity, filled + rows)
            for name in present:
                grown = np.empty(capacity)
                grown[:filled] = buffers[name][:filled]
                buffers[name] = grown
        for name in present:
            buffers[name][filled : filled + rows] = batch.column(name).to_numpy(zero_copy_only=False)
        filled += rows
        del batch
    release_arrow_memory()
    if not buffers:
        return {name: np.empty(0) for name in present}
    # a short file is estimated generously: copy rather than keep much unused room
    return {name: buffer[:filled] if filled >= 0.9 * buffer.size else buffer[:filled].copy() for name, buffer in buffers.items()}


def _read_parquet(path: Path, wanted: set[str], settings=None) -> RawTable:
    import pyarrow as pa
    import pyarrow.parquet

    try:
        parquet = pyarrow.parquet.ParquetFile(path)
        names = parquet.schema_arrow.names
        _refuse_duplicates(path, names)
        columns = {}
        for name in names:
            if name in wanted:  # one column at a time keeps the peak memory near the arrays themselves
                columns[name] = _parquet_values(parquet.read(columns=[name]).column(0))
    except (pa.ArrowException, OSError) as error:
        raise InputError(f"{shown(path)}: not a readable Parquet file ({_first_line(error)})") from None
    return RawTable(columns=columns, names=names)


def _read_mdf(path: Path, wanted: set[str], settings=None) -> RawTable:
    try:
        from asammdf import MDF
    except ImportError:
        raise InputError(f'{shown(path)}: reading MF4/MDF needs the optional extra: pip install "vestim[mdf]"') from None
    try:
        mdf = MDF(path)
    except Exception as error:  # asammdf raises many kinds on a bad file
        raise InputError(f"{shown(path)}: not a readable MDF file ({str(error).splitlines()[0] if str(error) else type(error).__name__})") from None
    names = sorted(mdf.channels_db)
    present = [name for name in names if name in wanted]
    if not present:
        return RawTable(columns={}, names=names)
    # the fastest of the wanted channels gives the time base; the others are interpolated onto it
    lengths = {name: len(mdf.get(name).timestamps) for name in present}
    base = max(lengths, key=lengths.get)
    frame = mdf.to_dataframe(channels=present, raster=base, time_from_zero=False)
    columns = {name: frame[name].to_numpy(dtype=float) for name in present}
    return RawTable(columns=columns, names=names, time=frame.index.to_numpy(dtype=float))


def _read_folder(path: Path, wanted: set[str]) -> RawTable:
    """A folder of one-column text files, each a signal named by its file stem."""
    files = {item.stem: item for item in sorted(path.iterdir()) if item.suffix == SIGNAL_SUFFIX}
    columns = {}
    for name in sorted(set(files) & wanted):
        try:
            columns[name] = np.loadtxt(files[name], dtype=float, ndmin=1)
        except (ValueError, OSError) as error:
            raise InputError(f"{shown(files[name])}: not a column of numbers ({str(error).splitlines()[0]})") from None
    lengths = {len(values) for values in columns.values()}
    if len(lengths) > 1:
        raise InputError(f"{shown(path)}: the signal files have different lengths ({sorted(lengths)})")
    return RawTable(columns=columns, names=list(files))


def _read_can(path: Path, wanted: set[str], settings=None) -> RawTable:
    from vestim.io.can import read_can

    series, units, names = read_can(path, wanted, None if settings is None else settings.dbc)
    return RawTable(columns={}, names=names, series=series, units=units)


def _read_ros(path: Path, wanted: set[str], settings=None) -> RawTable:
    from vestim.io.ros import read_ros

    series, topics = read_ros(path, wanted)
    return RawTable(columns={}, names=topics, series=series)


def numeric(path: Path, source_name: str, signal: str, values, first_row: int = 0) -> np.ndarray:
    """A source column of a :class:`RawTable` as float64; a non-number names the column and the row (the values' first is the file's ``first_row``)."""
    import pyarrow as pa

    if isinstance(values, np.ndarray):
        return values if values.dtype == np.float64 else values.astype(float)
    if pa.types.is_integer(values.type) or pa.types.is_floating(values.type) or pa.types.is_null(values.type):
        return values.to_numpy(zero_copy_only=False).astype(float, copy=False)
    import pandas as pd

    label = f"'{shown(source_name)}'" if source_name == signal else f"'{shown(source_name)}' ({signal})"
    try:
        text = pd.Series(values.cast(pa.string()).to_numpy(zero_copy_only=False), dtype=object)
    except pa.ArrowException:  # a list, struct or other nested column: no value of it is a number
        raise InputError(f"{shown(path)}: column {label} holds values of type {shown(values.type)}, not numbers") from None
    numbers = pd.to_numeric(text, errors="coerce").to_numpy(dtype=float)
    stripped = text.str.strip()
    blank = text.isna() | stripped.isin(["", "nan", "NaN", "NA"])
    bad = np.flatnonzero(np.isnan(numbers) & ~blank.to_numpy())
    if bad.size:
        row = int(bad[0])
        item = str(text.iloc[row])
        row += first_row
        excerpt = item if len(item) <= 30 else item[:27] + "..."
        raise InputError(f"{shown(path)}: column {label}, row {row + 1}: {shown(repr(excerpt))} is not a number")
    return numbers


def release_arrow_memory() -> None:
    """Hand the memory pyarrow's allocator kept after reading back to the system."""
    try:
        import pyarrow as pa

        pa.default_memory_pool().release_unused()
    except (ImportError, AttributeError):
        pass


@dataclass(frozen=True)
class LogFormat:
    """One log file format: its name, its suffixes, its reader and, where it reads a part at a time, its reader of parts."""

    name: str
    suffixes: tuple[str, ...]
    read: Callable  # (path, wanted, settings) -> RawTable
    parts: Callable | None  # (path, wanted, rows) -> Iterator[RawTable]; None: read whole, then cut
    own_times: bool = False  # each signal at its own times (RawTable.series): aligned on one time base


#: Every log format vestim reads (a file without a suffix is CSV; a folder of .txt signals is one log).
LOG_FORMATS = (
    LogFormat("CSV", (".csv", SIGNAL_SUFFIX), _read_csv, _iter_csv),
    LogFormat("Parquet", (".parquet", ".pq"), _read_parquet, _iter_parquet),
    LogFormat("MF4/MDF", (".mf4", ".mdf", ".dat"), _read_mdf, None),
    LogFormat("CAN log with a DBC", CAN_SUFFIXES, _read_can, None, own_times=True),
    LogFormat("MCAP", MCAP_SUFFIXES, _read_ros, None, own_times=True),
)
#: The suffixes a folder of logs is searched for: all but the signal files' and ``.dat`` (an MDF's, and many tools' own data).
#: ``.log`` is left out too: candump's suffix, and many programs' text logs.
LOG_SUFFIXES = tuple(suffix for entry in LOG_FORMATS for suffix in entry.suffixes if suffix not in (SIGNAL_SUFFIX, ".dat", ".log"))


def log_format(path: Path) -> LogFormat:
    """The :class:`LogFormat` of a log file by its suffix (none: CSV), or a one-line :class:`InputError`."""
    suffix = path.suffix.lower()
    for entry in LOG_FORMATS:
        if suffix in entry.suffixes or (suffix == "" and entry is LOG_FORMATS[0]):
            return entry
    known = ", ".join(entry.name for entry in LOG_FORMATS)
    raise InputError(f"{shown(path)}: unknown log format '{shown(suffix)}' ({known}, a ROS 2 bag or a folder of {SIGNAL_SUFFIX} signals)")
