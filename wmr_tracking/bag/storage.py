"""rosbag2 bags on disk: write raw CDR messages, read them back.

No rclpy here. :class:`BagWriter` makes a rosbag2 version-9 bag (Jazzy's format) in
MCAP (default) or sqlite3 storage: one connection per topic with its type, ``cdr``
serialization, the offered QoS profiles (rosbags' ``Qos``) and the type description hash
(RIHS01), and messages as raw CDR bytes stamped with their receive time [ns since the
epoch]. :class:`BagReader` reads such a bag (or any rosbag2 bag rosbags reads) back:
topics, types, QoS and messages in time order. Every failure is a :class:`BagError`
whose text says what is wrong, in one line.

Who writes what: sqlite3 files are rosbags' ``Writer``; MCAP files are the ``mcap``
package's ``Writer``, because Jazzy's channels carry the metadata key
``topic_type_hash``, which rosbags' MCAP writer cannot add through its public API.
``metadata.yaml`` and its copy inside the storage file are one mapping in rosbag2's key
order with ``ros_distro: jazzy``, dumped by PyYAML; the QoS lists in it are rosbags'
version-9 serialization (``dump_qos_v9``, what its own ``Writer`` writes).
"""

from __future__ import annotations

import contextlib
import errno
import os
import sqlite3
from collections.abc import Collection, Iterable, Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from importlib.metadata import version
from pathlib import Path
from types import TracebackType
from typing import Any, Literal, Protocol

import yaml
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.interfaces import Connection, ConnectionExtRosbag2, Nodetype, Qos
from rosbags.rosbag2 import Reader, StoragePlugin, Writer, WriterError

# Not re-exported by rosbags.rosbag2 (0.11.9), but the function its Writer uses for
# version 9; test_bag_storage.py checks its output against rosbags' own Writer.
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

ROSBAG2_VERSION: Literal[9] = 9
"""The metadata version Jazzy's rosbag2 writes."""

ROS_DISTRO = "jazzy"

STORAGE_IDS = ("mcap", "sqlite3")
"""Storage plugins, by rosbag2's ``storage_identifier``."""

MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"

_NO_MESSAGE_START = 2**63 - 1
"""The starting time rosbag2 (and rosbags) write for a bag without messages [ns]."""


class BagError(Exception):
    """A bag cannot be read or written; the text says why."""


class BagReadError(BagError):
    """A bag is missing, not a bag, corrupt or truncated."""


class BagWriteError(BagError):
    """A bag cannot be written."""


class OutputPathError(BagWriteError):
    """The output path exists and is not an empty directory."""


class DiskFullError(BagWriteError):
    """The file system ran out of space (or the file size limit was hit)."""


@dataclass(frozen=True)
class MessageDefinition:
    """A message definition as rosbag2 stores it (encoding ``ros2msg``, full text).

    ``type_hash`` is the RIHS01 hash of that definition, "" if it is not known.
    """

    encoding: str
    text: str
    type_hash: str = ""


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag."""

    name: str
    type: str
    serialization_format: str
    offered_qos: tuple[Qos, ...]
    type_hash: str
    message_count: int


@dataclass(frozen=True)
class BagMessage:
    """One message: topic, receive time [ns since the epoch], raw CDR bytes."""

    topic: str
    timestamp_ns: int
    data: bytes


# --- metadata in rosbag2's layout -----------------------------------------------------


def qos_yaml(profiles: Sequence[Qos]) -> str:
    """``offered_qos_profiles`` as the YAML text of an MCAP channel (version 9: names)."""
    return yaml.safe_dump(dump_qos_v9(list(profiles)), sort_keys=False).strip()


def dump_yaml(tree: object) -> str:
    """Block YAML of ``tree``, keys in their order, one line per scalar."""
    return yaml.safe_dump(tree, sort_keys=False, default_flow_style=False, width=2**16)


@dataclass
class _Topic:
    """A topic being written: what its metadata says, and its storage's key for it."""

    name: str
    type: str
    serialization_format: str
    offered_qos: tuple[Qos, ...]
    type_hash: str
    key: int
    message_count: int = 0


def bag_information(
    storage_id: str, file_name: str, topics: Sequence[_Topic], start_ns: int, end_ns: int
) -> dict[str, Any]:
    """``rosbag2_bagfile_information`` with the keys in the order Jazzy writes them.

    ``start_ns`` and ``end_ns`` are the first and last receive times [ns since the
    epoch]; without messages the start is ``2**63 - 1`` and the duration 0, as rosbag2's.
    """
    count = sum(t.message_count for t in topics)
    start = start_ns if count else _NO_MESSAGE_START
    duration = end_ns - start_ns if count else 0
    return {
        "version": ROSBAG2_VERSION,
        "storage_identifier": storage_id,
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": t.serialization_format,
                    "offered_qos_profiles": dump_qos_v9(list(t.offered_qos)),
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.message_count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
        ],
        "custom_data": None,
        "ros_distro": ROS_DISTRO,
    }


# --- storage files -------------------------------------------------------------------


class _Storage(Protocol):
    """One storage file of a bag being written."""

    path: Path

    def add_topic(self, topic: _Topic, definition: MessageDefinition) -> int:
        """Add ``topic`` (its ``key`` is not set yet); return the key to write it with."""
        ...

    def write(self, key: int, timestamp_ns: int, data: bytes) -> None:
        """Write one message of the topic ``key``."""
        ...

    def close(self, information: str) -> None:
        """Finish the file, with the bag information text stored inside it."""
        ...

    def abort(self) -> None:
        """Close the file without finishing it."""
        ...


class _McapStorage:
    """An MCAP file as Jazzy's rosbag2 writes it, through the mcap package's Writer.

    Profile ``ros2``; one ``ros2msg`` schema per type; one ``cdr`` channel per topic
    whose metadata holds ``offered_qos_profiles`` (YAML text) and ``topic_type_hash``;
    uncompressed chunks (rosbag2's default); the bag information in the metadata record
    ``rosbag2`` (key ``serialized_metadata``). Log and publish time are the receive time.
    """

    def __init__(self, directory: Path) -> None:
        directory.mkdir(mode=0o755, parents=True)
        self.path = directory / f"{directory.name}.mcap"
        self._file = self.path.open("xb")
        self._mcap = McapWriter(self._file, compression=CompressionType.NONE)
        self._mcap.start(profile="ros2", library=f"wmr_tracking (mcap {version('mcap')})")
        self._schemas: dict[str, int] = {}

    def add_topic(self, topic: _Topic, definition: MessageDefinition) -> int:
        schema = self._schemas.get(topic.type)
        if schema is None:
            schema = self._mcap.register_schema(
                topic.type, definition.encoding or "ros2msg", definition.text.encode()
            )
            self._schemas[topic.type] = schema
        metadata = {
            "offered_qos_profiles": qos_yaml(topic.offered_qos),
            "topic_type_hash": topic.type_hash,
        }
        return self._mcap.register_channel(topic.name, topic.serialization_format, schema, metadata)

    def write(self, key: int, timestamp_ns: int, data: bytes) -> None:
        self._mcap.add_message(key, timestamp_ns, data, timestamp_ns)

    def close(self, information: str) -> None:
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": information})
        self._mcap.finish()
        self._file.close()

    def abort(self) -> None:
        self._file.close()


class _Sqlite3Storage:
    """An sqlite3 file written by rosbags' Writer (version 9), as rosbag2's schema 4.

    The QoS text in ``topics`` is rosbags' YAML of the version-9 list (keys sorted: a
    YAML mapping has no order). rosbags names itself as the ``ros_distro``; :meth:`close`
    sets Jazzy's in the ``schema`` table and stores :func:`bag_information` in
    ``metadata`` (rosbags' own ``metadata.yaml`` is then replaced by :class:`BagWriter`).
    """

    def __init__(self, directory: Path) -> None:
        self._writer = Writer(
            directory, version=ROSBAG2_VERSION, storage_plugin=StoragePlugin.SQLITE3
        )
        self._writer.open()
        self.path = directory / f"{directory.name}.db3"
        self._connections: list[Connection] = []

    def add_topic(self, topic: _Topic, definition: MessageDefinition) -> int:
        connection = self._writer.add_connection(
            topic.name,
            topic.type,
            msgdef=definition.text,
            rihs01=topic.type_hash,
            serialization_format=topic.serialization_format,
            offered_qos_profiles=topic.offered_qos,
        )
        self._connections.append(connection)
        return len(self._connections) - 1

    def write(self, key: int, timestamp_ns: int, data: bytes) -> None:
        self._writer.write(self._connections[key], timestamp_ns, data)

    def close(self, information: str) -> None:
        self._writer.close()
        con = sqlite3.connect(self.path)
        try:
            with con:
                con.execute("UPDATE schema SET ros_distro = ?", (ROS_DISTRO,))
                con.execute("UPDATE metadata SET metadata = ?", (information,))
        finally:
            con.close()

    def abort(self) -> None:
        self._writer.abort()


# --- message definitions -------------------------------------------------------------


def _ament_prefixes() -> list[Path]:
    return [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]


def _referenced_types(field_type: Any) -> Iterator[str]:
    kind, detail = field_type
    if kind == Nodetype.NAME:
        yield str(detail)
    elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        yield from _referenced_types(detail[0])


def _load_msg_files(type_name: str, prefixes: Sequence[Path]) -> dict[str, Any]:
    """Parse ``type_name`` and all it uses from ``share/<pkg>/msg/*.msg`` files."""
    found: dict[str, Any] = {}
    todo = [type_name]
    while todo:
        name = todo.pop()
        if name in found:
            continue
        pkg, _, base = name.partition("/msg/")
        candidates = [p / "share" / pkg / "msg" / f"{base}.msg" for p in prefixes]
        path = next((c for c in candidates if c.is_file()), None)
        if path is None:
            raise LookupError(f"no {pkg}/msg/{base}.msg under AMENT_PREFIX_PATH")
        types = get_types_from_msg(path.read_text(encoding="utf-8"), name)
        found.update(types)
        for _, fields in types.values():
            for _, field_type in fields:
                todo.extend(_referenced_types(field_type))
    return found


@cache
def find_message_definition(type_name: str, type_hash: str = "") -> MessageDefinition:
    """Find the ``ros2msg`` definition of ``type_name`` whose RIHS01 hash is ``type_hash``.

    Looks in rosbags' Jazzy type store, then in the ``.msg`` files of the ament index
    (``AMENT_PREFIX_PATH``), as rosbag2 does. Gives the empty definition if neither has
    the type with that hash (an empty ``type_hash`` accepts any): the bag stays playable, but
    readers that need the schema cannot decode that topic.
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    if type_name in store.fielddefs and type_hash in ("", store.hash_rihs01(type_name)):
        text = store.generate_msgdef(type_name, ros_version=2)[0]
        return MessageDefinition("ros2msg", text, store.hash_rihs01(type_name))
    try:
        types = _load_msg_files(type_name, _ament_prefixes())
        store = get_typestore(Stores.EMPTY)
        store.register(types)
        if type_hash in ("", store.hash_rihs01(type_name)):
            text = store.generate_msgdef(type_name, ros_version=2)[0]
            return MessageDefinition("ros2msg", text, store.hash_rihs01(type_name))
    except Exception:
        pass
    return MessageDefinition("", "")


# --- writing -------------------------------------------------------------------------


def check_output_path(path: str | os.PathLike[str]) -> Path:
    """``path`` if a bag may be created there: it does not exist or is an empty directory.

    Raises :class:`OutputPathError` otherwise; nothing on disk is changed.
    """
    out = Path(path)
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise OutputPathError(f"output path {out} exists and is not a directory; not touching it")
    if out.is_dir() and any(out.iterdir()):
        raise OutputPathError(f"output path {out} exists and is not empty; not overwriting it")
    return out


def _space_error(exc: BaseException) -> bool:
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
        return True
    return isinstance(exc, sqlite3.Error) and "full" in str(exc).lower()


class BagWriter:
    """A new rosbag2 bag (version 9) at ``path`` in ``storage`` (``mcap`` or ``sqlite3``).

    Use it as a context manager, or call :meth:`close` (finalizes the bag and writes
    ``metadata.yaml``) or :meth:`abort`. After a :class:`DiskFullError` the writer is
    aborted and the partial bag stays where it is, without ``metadata.yaml``.
    """

    def __init__(self, path: str | os.PathLike[str], storage: str = "mcap") -> None:
        if storage not in STORAGE_IDS:
            raise BagWriteError(
                f"unknown storage {storage!r}: expected one of {', '.join(STORAGE_IDS)}"
            )
        self.path = check_output_path(path)
        self.storage = storage
        if self.path.is_dir():
            self.path.rmdir()  # empty: the storage creates the directory itself
        self._topics: dict[str, _Topic] = {}
        self._start_ns = _NO_MESSAGE_START
        self._end_ns = 0
        self._open = False
        try:
            self._storage: _Storage = (
                _McapStorage(self.path) if storage == "mcap" else _Sqlite3Storage(self.path)
            )
        except WriterError as exc:
            raise BagWriteError(f"cannot create bag {self.path}: {exc}") from None
        except (OSError, sqlite3.Error) as exc:
            raise self._error(exc, "creating") from None
        self._open = True

    def _error(self, exc: BaseException, doing: str) -> BagWriteError:
        """Abort and describe ``exc``, which happened while ``doing``."""
        self.abort()
        if _space_error(exc):
            return DiskFullError(
                f"no space left on device while {doing} bag {self.path}: "
                "recording stopped, that bag is incomplete"
            )
        return BagWriteError(f"error while {doing} bag {self.path}: {exc}")

    @property
    def topics(self) -> list[str]:
        """The topics added so far."""
        return list(self._topics)

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(t.message_count for t in self._topics.values())

    def count(self, topic: str) -> int:
        """Messages written so far on ``topic``."""
        entry = self._topics.get(topic)
        return entry.message_count if entry else 0

    def add_topic(
        self,
        name: str,
        type_name: str,
        *,
        offered_qos: Iterable[Qos] = (),
        type_hash: str = "",
        serialization_format: str = "cdr",
        definition: MessageDefinition | None = None,
    ) -> None:
        """Add a topic; ``definition`` defaults to :func:`find_message_definition`.

        ``type_hash`` (RIHS01) defaults to the hash of the definition found.
        """
        if not self._open:
            raise BagWriteError(f"bag {self.path} is closed")
        if name in self._topics:
            raise BagWriteError(f"topic {name} is already in bag {self.path}")
        if definition is None:
            definition = find_message_definition(type_name, type_hash)
        type_hash = type_hash or definition.type_hash
        if not type_hash:
            raise BagWriteError(
                f"cannot add topic {name} to bag {self.path}: the type hash of {type_name} "
                "is not known"
            )
        topic = _Topic(name, type_name, serialization_format, tuple(offered_qos), type_hash, 0)
        try:
            topic.key = self._storage.add_topic(topic, definition)
        except WriterError as exc:
            raise BagWriteError(f"cannot add topic {name} to bag {self.path}: {exc}") from None
        except (OSError, sqlite3.Error) as exc:
            raise self._error(exc, "writing") from None
        self._topics[name] = topic

    def write(self, topic: str, data: bytes, timestamp_ns: int) -> None:
        """Write one message of ``topic``: raw CDR ``data`` received at ``timestamp_ns``."""
        entry = self._topics.get(topic)
        if entry is None:
            raise BagWriteError(f"topic {topic} was not added to bag {self.path}")
        if not self._open:
            raise BagWriteError(f"bag {self.path} is closed")
        try:
            self._storage.write(entry.key, timestamp_ns, data)
        except (OSError, sqlite3.Error) as exc:
            raise self._error(exc, "writing") from None
        entry.message_count += 1
        self._start_ns = min(self._start_ns, timestamp_ns)
        self._end_ns = max(self._end_ns, timestamp_ns)

    def close(self) -> None:
        """Finalize the bag: index, summary and ``metadata.yaml``. Idempotent."""
        if not self._open:
            return
        info = bag_information(
            self.storage,
            self._storage.path.name,
            list(self._topics.values()),
            self._start_ns,
            self._end_ns,
        )
        try:
            self._storage.close(dump_yaml(info))
            self._open = False
            meta = self.path / "metadata.yaml"
            tmp = meta.with_suffix(".yaml.tmp")
            tmp.write_text(dump_yaml({"rosbag2_bagfile_information": info}), encoding="utf-8")
            tmp.replace(meta)
        except (OSError, sqlite3.Error) as exc:
            raise self._error(exc, "finalizing") from None

    def abort(self) -> None:
        """Close the files without finalizing. Idempotent."""
        if self._open:
            self._open = False
            with contextlib.suppress(Exception):  # after a failure: best effort
                self._storage.abort()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


# --- reading -------------------------------------------------------------------------


def _check_storage_file(path: Path) -> None:
    """Raise :class:`BagReadError` if ``path`` is visibly not a whole MCAP/sqlite3 file."""
    size = path.stat().st_size
    with path.open("rb") as f:
        head = f.read(len(SQLITE_MAGIC))
        if path.suffix == ".mcap":
            if size == 0:
                raise BagReadError(f"{path} is empty")
            if not head.startswith(MCAP_MAGIC):
                raise BagReadError(f"{path} is not an MCAP file (bad magic at its start)")
            f.seek(max(0, size - len(MCAP_MAGIC)))
            if size < 2 * len(MCAP_MAGIC) or f.read() != MCAP_MAGIC:
                raise BagReadError(
                    f"{path} is truncated: the MCAP file ends without its footer "
                    "(was the recording killed, or the file cut?)"
                )
        elif path.suffix == ".db3" and head != SQLITE_MAGIC:
            raise BagReadError(f"{path} is not an sqlite3 database (bad header)")


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().rstrip(".") or type(exc).__name__
    return text.replace("\n", " ")


class BagReader:
    """A rosbag2 bag (a directory with ``metadata.yaml``, or one ``.mcap``/``.db3`` file).

    Opening checks that the bag is whole; :meth:`messages` yields its messages in time
    order. Use it as a context manager or call :meth:`close`.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise BagReadError(f"bag {self.path} does not exist")
        if self.path.is_dir():
            meta = self.path / "metadata.yaml"
            if not meta.is_file():
                raise BagReadError(
                    f"{self.path} is not a rosbag2 bag: it has no metadata.yaml "
                    "(an unfinished recording, or not a bag directory)"
                )
            files = self._storage_files(meta)
        elif self.path.suffix in (".mcap", ".db3"):
            files = [self.path]
        else:
            raise BagReadError(
                f"{self.path} is not a rosbag2 bag: expected a bag directory, "
                "an .mcap or a .db3 file"
            )
        try:
            for file in files:
                _check_storage_file(file)
            self._reader = Reader(self.path)
            self._reader.open()
        except BagReadError:
            raise
        except Exception as exc:
            raise BagReadError(f"cannot read bag {self.path}: {_reason(exc)}") from None
        try:
            self.topics: dict[str, TopicInfo] = self._topics()
        except (ValueError, KeyError) as exc:
            self._reader.close()
            raise BagReadError(f"cannot read bag {self.path}: {_reason(exc)}") from None

    def _storage_files(self, meta: Path) -> list[Path]:
        try:
            info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
            names = [Path(str(p)).name for p in info["relative_file_paths"]]
            version = int(info["version"])
        except (yaml.YAMLError, UnicodeDecodeError) as exc:
            raise BagReadError(
                f"cannot read bag {self.path}: {meta} is not YAML ({_reason(exc)})"
            ) from None
        except (KeyError, TypeError, ValueError) as exc:
            raise BagReadError(
                f"cannot read bag {self.path}: {meta} is not rosbag2 metadata "
                f"(missing or bad {_reason(exc)})"
            ) from None
        if version > ROSBAG2_VERSION:
            raise BagReadError(
                f"cannot read bag {self.path}: rosbag2 version {version} is newer than "
                f"{ROSBAG2_VERSION} (Jazzy)"
            )
        files = [self.path / n for n in names]
        if missing := [str(f) for f in files if not f.is_file()]:
            raise BagReadError(
                f"cannot read bag {self.path}: storage file missing: {', '.join(missing)}"
            )
        return files

    def _topics(self) -> dict[str, TopicInfo]:
        topics: dict[str, TopicInfo] = {}
        for c in self._reader.connections:
            ext = c.ext
            if not isinstance(ext, ConnectionExtRosbag2):
                continue
            topics[c.topic] = TopicInfo(
                name=c.topic,
                type=c.msgtype,
                serialization_format=ext.serialization_format,
                offered_qos=tuple(ext.offered_qos_profiles),
                type_hash=c.digest,
                message_count=c.msgcount,
            )
        return topics

    @property
    def storage_id(self) -> str:
        """``mcap`` or ``sqlite3``."""
        return "sqlite3" if self._storage_suffix() == ".db3" else "mcap"

    def _storage_suffix(self) -> str:
        if self.path.is_dir():
            return ".db3" if any(self.path.glob("*.db3")) else ".mcap"
        return self.path.suffix

    @property
    def message_count(self) -> int:
        """Messages in the bag."""
        return int(self._reader.message_count)

    @property
    def start_ns(self) -> int:
        """Receive time of the first message [ns since the epoch]; 0 if empty."""
        return int(self._reader.start_time) if self.message_count else 0

    @property
    def end_ns(self) -> int:
        """Receive time of the last message [ns since the epoch]; 0 if empty."""
        return int(self._reader.end_time) - 1 if self.message_count else 0

    @property
    def duration_ns(self) -> int:
        """Time from the first to the last message [ns]."""
        return self.end_ns - self.start_ns

    def messages(self, topics: Collection[str] | None = None) -> Iterator[BagMessage]:
        """Yield the messages of ``topics`` (all if None) in time order.

        Raises :class:`BagReadError` at the first record that cannot be read, and at the
        end if fewer or more messages were read than the bag's metadata counts.
        """
        wanted = [c for c in self._reader.connections if topics is None or c.topic in topics]
        if not wanted:
            return
        count = 0
        try:
            for connection, timestamp, data in self._reader.messages(connections=wanted):
                yield BagMessage(connection.topic, int(timestamp), bytes(data))
                count += 1
        except Exception as exc:
            raise BagReadError(
                f"bag {self.path} is corrupt after {count} messages: {_reason(exc)}"
            ) from None
        expected = sum(c.msgcount for c in wanted)
        if count != expected:
            raise BagReadError(
                f"bag {self.path} is corrupt: its metadata counts {expected} messages, "
                f"but {count} could be read"
            )

    def close(self) -> None:
        """Close the storage files. Idempotent."""
        if self._reader.is_open:
            self._reader.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
