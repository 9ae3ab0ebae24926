"""ROS 2 bags and MCAP files, read without a ROS installation.

An ``.mcap`` file is read with the ``mcap`` library; a ROS 2 bag (a folder with its
``metadata.yaml``, sqlite3 or MCAP storage) with rosbags.  Messages are deserialized by
rosbags (CDR) from the message definitions the file itself carries, so custom message types
need nothing installed; MCAP messages in JSON are read too.

A column map names a signal ``topic.field.path``: the topic (the longest of the file's topics
the name starts with), then the fields, with ``[i]`` for an element of an array, e.g.
``/imu/data.linear_acceleration.x`` or ``/wheels.speeds[2]``.  A message's time is its
``header.stamp`` where it has a non-zero one (when the sensor measured), else the time it
was logged.  Each signal keeps its own timestamps; :func:`vestim.io.signals.align` puts
them on one time base.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from vestim.errors import InputError, shown

#: The MCAP suffix.
MCAP_SUFFIXES = (".mcap",)
#: The file that makes a folder a ROS 2 bag.
BAG_METADATA = "metadata.yaml"
#: One step of a field path: a name, or a name and an index.
_FIELD = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


def is_bag(path: Path) -> bool:
    """Whether ``path`` is a ROS 2 bag folder."""
    return path.is_dir() and (path / BAG_METADATA).is_file()


def split_names(names: set, topics: list, path: Path) -> dict:
    """Source name -> (topic, field steps); a name on no topic of the file is a one-line error."""
    found = {}
    by_length = sorted(topics, key=len, reverse=True)
    for name in sorted(names):
        topic = next((item for item in by_length if name.startswith(item + ".")), None)
        if topic is None:
            shown_topics = ", ".join(sorted(topics)[:10])
            raise InputError(f"{shown(path)}: '{shown(name)}' names no topic of the file (give topic.field.path; its topics: {shown(shown_topics)})")
        steps = []
        for part in name[len(topic) + 1 :].split("."):
            match = _FIELD.match(part)
            if match is None:
                raise InputError(f"{shown(path)}: '{shown(name)}': '{shown(part)}' is not a field (name or name[index])")
            steps.append((match.group(1), None if match.group(2) is None else int(match.group(2))))
        found[name] = (topic, tuple(steps))
    return found


def _field(message, steps, name: str, path: Path) -> float:
    value = message
    for field, index in steps:
        try:
            value = value[field] if isinstance(value, dict) else getattr(value, field)
            if index is not None:
                value = value[index]
        except (AttributeError, KeyError, IndexError, TypeError):
            raise InputError(f"{shown(path)}: '{shown(name)}': the messages have no field '{shown(field)}'" + ("" if index is None else f" with an element {index}")) from None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{shown(path)}: '{shown(name)}' is not a number in the messages (it is a {type(value).__name__})")
    return float(value)


def _stamp(message, log_time_ns: int) -> float:
    """The message's header stamp [s] where it has a non-zero one, else its log time."""
    header = message.get("header") if isinstance(message, dict) else getattr(message, "header", None)
    stamp = None if header is None else (header.get("stamp") if isinstance(header, dict) else getattr(header, "stamp", None))
    if stamp is not None:
        get = stamp.get if isinstance(stamp, dict) else lambda key, default=0: getattr(stamp, key, default)
        seconds, nanoseconds = get("sec", 0), get("nanosec", get("nsec", 0))
        if seconds or nanoseconds:
            return float(seconds) + 1e-9 * float(nanoseconds)
    return 1e-9 * float(log_time_ns)


def read_ros(path: Path, wanted: set) -> tuple[dict, list]:
    """``(series, names)``: source name -> (times [s], values) of an MCAP file or a ROS 2 bag, and every topic in it."""
    try:
        import mcap.reader  # noqa: F401
        import rosbags.typesys  # noqa: F401
    except ImportError:
        raise InputError(f'{shown(path)}: reading ROS 2 bags and MCAP files needs the optional extra: pip install "vestim[ros]"') from None
    if is_bag(path):
        return _read_bag(path, wanted)
    return _read_mcap(path, wanted)


def _collected(messages, fields: dict, path: Path) -> dict:
    """Source name -> (times [s], values) of ``messages`` (``(topic, decoded message, log time [ns])``, in the file's order) for each of ``fields``."""
    collected = {name: ([], []) for name in fields}
    for topic, decoded, log_time in messages:
        time = _stamp(decoded, log_time)
        for name, (wanted_topic, steps) in fields.items():
            if wanted_topic == topic:
                collected[name][0].append(time)
                collected[name][1].append(_field(decoded, steps, name, path))
    return {name: (np.asarray(times, dtype=float), np.asarray(values, dtype=float)) for name, (times, values) in collected.items() if times}


def _read_mcap(path: Path, wanted: set) -> tuple[dict, list]:
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as handle:
            reader = make_reader(handle)
            summary = reader.get_summary()
            channels = {} if summary is None else summary.channels
            topics = sorted({channel.topic for channel in channels.values()})
            fields = split_names(wanted, topics, path)
            decoders = {}

            def messages():
                for schema, channel, message in reader.iter_messages(topics=sorted({topic for topic, _ in fields.values()})):
                    if channel.id not in decoders:
                        decoders[channel.id] = _decoder(schema, channel, path)
                    yield channel.topic, decoders[channel.id](message.data), message.log_time

            series = _collected(messages(), fields, path)
    except InputError:
        raise
    except (McapError, OSError, ValueError, KeyError, EOFError) as error:
        first = (str(error).splitlines() or [type(error).__name__])[0]
        raise InputError(f"{shown(path)}: not a readable MCAP file ({shown(first)})") from None
    return series, topics


def _decoder(schema, channel, path: Path):
    """A function of a message's bytes to the message, for an MCAP channel (ROS 2 CDR with its ``ros2msg`` schema, or JSON)."""
    if channel.message_encoding == "json":
        return lambda data: json.loads(data)
    if channel.message_encoding != "cdr" or schema is None or schema.encoding != "ros2msg":
        raise InputError(f"{shown(path)}: topic '{shown(channel.topic)}' is encoded as '{shown(channel.message_encoding)}': vestim reads ROS 2 CDR and JSON messages")
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    store = get_typestore(Stores.EMPTY)
    try:
        store.register(get_types_from_msg(schema.data.decode("utf-8"), schema.name))
    except Exception as error:  # rosbags raises its own kinds on a definition it cannot parse
        raise InputError(f"{shown(path)}: the message definition of '{shown(schema.name)}' does not parse ({shown(str(error).splitlines()[0] if str(error) else type(error).__name__)})") from None
    return lambda data: store.deserialize_cdr(data, schema.name)


def _read_bag(path: Path, wanted: set) -> tuple[dict, list]:
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.EMPTY)) as reader:
            topics = sorted({connection.topic for connection in reader.connections})
            fields = split_names(wanted, topics, path)
            needed = {topic for topic, _ in fields.values()}
            connections = [connection for connection in reader.connections if connection.topic in needed]
            messages = (
                (connection.topic, reader.deserialize(data, connection.msgtype), log_time) for connection, log_time, data in reader.messages(connections=connections)
            )  # fmt: skip
            series = _collected(messages, fields, path)
    except InputError:
        raise
    except (AnyReaderError, OSError, ValueError, KeyError) as error:
        first = (str(error).splitlines() or [type(error).__name__])[0]
        raise InputError(f"{shown(path)}: not a readable ROS 2 bag ({shown(first)})") from None
    return series, topics


__all__ = ["BAG_METADATA", "MCAP_SUFFIXES", "is_bag", "read_ros", "split_names"]
