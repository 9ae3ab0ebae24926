"""Raw CAN logs decoded with a DBC: candump ``.log``, Vector ``.asc`` and ``.blf``, PEAK ``.trc``.

python-can reads the frames (:class:`can.LogReader`: every one of these formats), cantools
reads the database (DBC, KCD, SYM, ARXML); the wanted signals are then decoded for all frames
of a message at once, with numpy, from the database's definition of each signal (start bit,
length, byte order, sign, scale, offset): decoding a frame at a time in Python is the slower
of the two by far (benchmarks/can_decode.py).  Tests hold the result equal to cantools' own
:meth:`~cantools.database.can.Message.decode`.

A column map names a signal ``Message.Signal`` (or ``0x1A0.Signal``: the frame id); the
database comes from its ``[log] dbc``.  Each signal keeps its own timestamps (the frames');
:func:`vestim.io.signals.align` puts them on one time base.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vestim.errors import InputError, shown

#: The CAN log formats (python-can reads each by its suffix).
CAN_SUFFIXES = (".log", ".asc", ".blf", ".trc")
#: The longest signal [bits] decoded: a signal and its bit offset must fit one 64-bit word.
LONGEST_SIGNAL = 57


@dataclass(frozen=True)
class CanFrames:
    """The frames of one message: their times [s] and payloads (one row of bytes each, zero-padded) and lengths."""

    times: np.ndarray
    payloads: np.ndarray  # (frames, bytes) uint8
    lengths: np.ndarray  # each frame's data length [bytes]


def _optional(module: str, path: Path):
    """The module of the ``can`` extra, or a one-line error saying how to install it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise InputError(f'{shown(path)}: reading CAN logs needs the optional extra: pip install "vestim[can]"') from None


def load_database(path: Path | None, log: Path):
    """The CAN database of a log (a column map's ``[log] dbc``), or a one-line :class:`InputError`."""
    if path is None:
        raise InputError(f"{shown(log)}: a CAN log needs its database: give it in the column map's [log] table, dbc = \"car.dbc\"")
    cantools = _optional("cantools", log)
    if not path.is_file():
        raise InputError(f"{shown(path)}: CAN database not found")
    try:
        return cantools.database.load_file(str(path), strict=False)
    except Exception as error:  # cantools raises many kinds on a file it cannot parse
        first = (str(error).splitlines() or [type(error).__name__])[0]
        raise InputError(f"{shown(path)}: not a CAN database cantools can read ({shown(first)})") from None


def wanted_signals(database, names, database_path: Path) -> dict:
    """Source name ``Message.Signal`` -> (message, signal) of the database; an unknown one is a one-line error."""
    found = {}
    for name in sorted(names):
        message_name, dot, signal_name = name.partition(".")
        if not dot or not message_name or not signal_name:
            raise InputError(f"{shown(database_path)}: '{shown(name)}' is not a CAN signal name: give it as Message.Signal (or 0x1A0.Signal)")
        message = _message(database, message_name, database_path)
        signal = next((item for item in message.signals if item.name == signal_name), None)
        if signal is None:
            known = ", ".join(item.name for item in message.signals[:12])
            raise InputError(f"{shown(database_path)}: message '{shown(message.name)}' has no signal '{shown(signal_name)}' (it has {known})")
        if signal.multiplexer_ids is not None:
            raise InputError(f"{shown(database_path)}: signal '{shown(name)}' is multiplexed: vestim decodes plain signals only")
        if signal.length > LONGEST_SIGNAL or (signal.is_float and signal.length not in (32, 64)):
            raise InputError(f"{shown(database_path)}: signal '{shown(name)}' of {signal.length} bits is not one vestim decodes (at most {LONGEST_SIGNAL} bits, floats of 32 or 64)")
        found[name] = (message, signal)
    return found


def _message(database, name: str, database_path: Path):
    if name.lower().startswith("0x"):
        try:
            frame_id = int(name, 16)
        except ValueError:
            frame_id = None
        message = next((item for item in database.messages if item.frame_id == frame_id), None)
        if message is None:
            raise InputError(f"{shown(database_path)}: no message with frame id {shown(name)}")
        return message
    message = next((item for item in database.messages if item.name == name), None)
    if message is None:
        raise InputError(f"{shown(database_path)}: no message '{shown(name)}' in the database")
    return message


def read_frames(path: Path, frame_ids: set) -> dict:
    """Frame id -> :class:`CanFrames` of the frames of a CAN log whose ids are in ``frame_ids`` (python-can's reader of the suffix)."""
    can = _optional("can", path)
    times, payloads = {frame_id: [] for frame_id in frame_ids}, {frame_id: [] for frame_id in frame_ids}
    try:
        with can.LogReader(str(path)) as reader:
            for frame in reader:
                frame_id = frame.arbitration_id
                if frame_id in times and not frame.is_error_frame and not frame.is_remote_frame:
                    times[frame_id].append(frame.timestamp)
                    payloads[frame_id].append(bytes(frame.data))
    except Exception as error:  # python-can raises many kinds on a broken file
        first = (str(error).splitlines() or [type(error).__name__])[0]
        raise InputError(f"{shown(path)}: not a readable CAN log ({shown(first)})") from None
    return {frame_id: _frames(times[frame_id], payloads[frame_id]) for frame_id in frame_ids}


def _frames(times: list, payloads: list) -> CanFrames:
    lengths = np.fromiter((len(item) for item in payloads), dtype=np.int64, count=len(payloads))
    width = int(lengths.max(initial=8))
    block = np.zeros((len(payloads), width), dtype=np.uint8)
    if payloads:
        if np.all(lengths == width):
            block = np.frombuffer(b"".join(payloads), dtype=np.uint8).reshape(len(payloads), width)
        else:
            for row, item in enumerate(payloads):
                block[row, : len(item)] = np.frombuffer(item, dtype=np.uint8)
    return CanFrames(times=np.asarray(times, dtype=float), payloads=block, lengths=lengths)


def decode(frames: CanFrames, signal) -> np.ndarray:
    """One signal of every frame of its message, in the database's physical unit (scale and offset applied); NaN where a frame is too short."""
    if signal.byte_order == "little_endian":
        first_bit, last_bit = signal.start, signal.start + signal.length - 1
        first_byte, last_byte = first_bit // 8, last_bit // 8
        window = _word(frames.payloads, first_byte, last_byte, little=True)
        raw = (window >> np.uint64(first_bit - 8 * first_byte)) & np.uint64((1 << signal.length) - 1)
    else:  # Motorola: the start bit is the most significant bit, numbered within its byte from the least significant
        most = 8 * (signal.start // 8) + 7 - signal.start % 8  # counted from byte 0's most significant bit
        least = most + signal.length - 1
        first_byte, last_byte = most // 8, least // 8
        window = _word(frames.payloads, first_byte, last_byte, little=False)
        shift = 8 * (last_byte - first_byte + 1) - 1 - (least - 8 * first_byte)
        raw = (window >> np.uint64(shift)) & np.uint64((1 << signal.length) - 1)
    if signal.is_float:
        values = raw.astype(np.uint32).view(np.float32).astype(float) if signal.length == 32 else raw.view(np.float64).copy()
    elif signal.is_signed:
        values = np.where(raw >= np.uint64(1 << (signal.length - 1)), raw.astype(float) - float(1 << signal.length), raw.astype(float))
    else:
        values = raw.astype(float)
    values = values * float(signal.scale) + float(signal.offset)
    values[frames.lengths <= last_byte] = np.nan
    return values


def _word(payloads: np.ndarray, first_byte: int, last_byte: int, little: bool) -> np.ndarray:
    """The bytes ``first_byte..last_byte`` of every payload as one unsigned integer (little- or big-endian)."""
    count = last_byte - first_byte + 1
    width = payloads.shape[1]
    word = np.zeros(payloads.shape[0], dtype=np.uint64)
    for index in range(count):
        byte = first_byte + index
        column = payloads[:, byte].astype(np.uint64) if byte < width else np.zeros(payloads.shape[0], dtype=np.uint64)
        word |= column << np.uint64(8 * index if little else 8 * (count - 1 - index))
    return word


def read_can(path: Path, wanted: set, database_path: Path | None) -> tuple[dict, dict, list]:
    """``(series, units, names)`` of a CAN log: source name -> (times [s], values), source name -> the database's unit, every signal name of the database."""
    database = load_database(database_path, path)
    signals = wanted_signals(database, wanted, database_path)  # the names the column map gives (vestim.io.logs asks for no others)
    frames = read_frames(path, {message.frame_id for message, _ in signals.values()})
    series, units = {}, {}
    for name, (message, signal) in signals.items():
        of_message = frames[message.frame_id]
        if of_message.times.size == 0:
            continue  # absent: a required signal is refused by name where the log is mapped
        series[name] = (of_message.times, decode(of_message, signal))
        units[name] = signal.unit
    names = [f"{message.name}.{signal.name}" for message in database.messages for signal in message.signals]
    return series, units, names


__all__ = ["CAN_SUFFIXES", "CanFrames", "decode", "load_database", "read_can", "read_frames", "wanted_signals"]
