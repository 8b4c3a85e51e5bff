"""rosbag2 bags on disk through rosbags: write raw CDR messages, read them back.

No rclpy here. :class:`BagWriter` makes a rosbag2 version-9 bag (Jazzy's format) in
MCAP (default) or sqlite3 storage: one connection per topic with its type, ``cdr``
serialization, the offered QoS profiles and the type description hash (RIHS01), and
messages as raw CDR bytes stamped with their receive time [ns since the epoch].
:class:`BagReader` reads such a bag (or any rosbag2 bag rosbags reads) back: topics,
types, QoS and messages in time order. Every failure is a :class:`BagError` whose text
says what is wrong, in one line.

On top of rosbags' writer this module writes what Jazzy's rosbag2 writes and rosbags
does not: ``metadata.yaml`` (and the copy inside the storage file) in rosbag2's key
order with ``ros_distro: jazzy``, the QoS text in yaml-cpp's layout, and, in MCAP, the
channel metadata key ``topic_type_hash``.
"""

from __future__ import annotations

import contextlib
import errno
import os
import sqlite3
from collections.abc import Collection, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from io import BytesIO
from pathlib import Path
from types import TracebackType
from typing import Any, Literal, cast

import yaml
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    Nodetype,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer, WriterError
from rosbags.rosbag2.storage_mcap import Channel, McapWriter, write_channel, write_string
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from wmr_tracking.bag.qos import (
    Durability,
    History,
    Liveliness,
    QosError,
    QosProfile,
    Reliability,
    block_yaml,
    from_dicts,
    to_dicts,
    to_yaml,
)

ROSBAG2_VERSION: Literal[9] = 9
"""The metadata version Jazzy's rosbag2 writes."""

ROS_DISTRO = "jazzy"

STORAGE_IDS = ("mcap", "sqlite3")
"""Storage plugins, by rosbag2's ``storage_identifier``."""

MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"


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
    offered_qos: tuple[QosProfile, ...]
    type_hash: str
    message_count: int


@dataclass(frozen=True)
class BagMessage:
    """One message: topic, receive time [ns since the epoch], raw CDR bytes."""

    topic: str
    timestamp_ns: int
    data: bytes


# --- QoS between this package and rosbags --------------------------------------------


def _qos_time(ns: int) -> QosTime:
    sec, nsec = divmod(ns, 1_000_000_000)
    return QosTime(sec, nsec)


def to_rosbags_qos(profile: QosProfile) -> Qos:
    """Convert ``profile`` to a rosbags ``Qos``."""
    return Qos(
        QosHistory(int(profile.history)),
        profile.depth,
        QosReliability(int(profile.reliability)),
        QosDurability(int(profile.durability)),
        _qos_time(profile.deadline_ns),
        _qos_time(profile.lifespan_ns),
        QosLiveliness(int(profile.liveliness)),
        _qos_time(profile.liveliness_lease_duration_ns),
        profile.avoid_ros_namespace_conventions,
    )


def _ns(time: QosTime) -> int:
    return min(time.sec * 1_000_000_000 + time.nsec, 2**63 - 1)


def from_rosbags_qos(qos: Qos) -> QosProfile:
    """Convert a rosbags ``Qos`` to a :class:`QosProfile`."""
    return QosProfile(
        history=History(qos.history.value),
        depth=qos.depth,
        reliability=Reliability(qos.reliability.value),
        durability=Durability(qos.durability.value),
        deadline_ns=_ns(qos.deadline),
        lifespan_ns=_ns(qos.lifespan),
        liveliness=Liveliness(qos.liveliness.value),
        liveliness_lease_duration_ns=_ns(qos.liveliness_lease_duration),
        avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions,
    )


def _connection_qos_text(connection: Connection) -> str:
    ext = cast(ConnectionExtRosbag2, connection.ext)
    return to_yaml(from_rosbags_qos(q) for q in ext.offered_qos_profiles)


# --- metadata in Jazzy's layout ------------------------------------------------------


def jazzy_bag_information(info: Mapping[str, Any]) -> dict[str, Any]:
    """``rosbag2_bagfile_information`` in the key order and form Jazzy writes."""
    topics = []
    for entry in info["topics_with_message_count"]:
        meta = entry["topic_metadata"]
        qos = meta.get("offered_qos_profiles", [])
        if isinstance(qos, str):
            qos = yaml.safe_load(qos) if qos.strip() else []
        topics.append(
            {
                "topic_metadata": {
                    "name": meta["name"],
                    "type": meta["type"],
                    "serialization_format": meta["serialization_format"],
                    "offered_qos_profiles": to_dicts(from_dicts(qos)),
                    "type_description_hash": meta.get("type_description_hash", ""),
                },
                "message_count": entry["message_count"],
            }
        )
    return {
        "version": info["version"],
        "storage_identifier": info["storage_identifier"],
        "duration": {"nanoseconds": info["duration"]["nanoseconds"]},
        "starting_time": {
            "nanoseconds_since_epoch": info["starting_time"]["nanoseconds_since_epoch"]
        },
        "message_count": info["message_count"],
        "topics_with_message_count": topics,
        "compression_format": info.get("compression_format", ""),
        "compression_mode": info.get("compression_mode", ""),
        "relative_file_paths": list(info["relative_file_paths"]),
        "files": [
            {
                "path": f["path"],
                "starting_time": {
                    "nanoseconds_since_epoch": f["starting_time"]["nanoseconds_since_epoch"]
                },
                "duration": {"nanoseconds": f["duration"]["nanoseconds"]},
                "message_count": f["message_count"],
            }
            for f in info.get("files", [])
        ],
        "custom_data": dict(info["custom_data"]) if info.get("custom_data") else None,
        "ros_distro": ROS_DISTRO,
    }


def _jazzy_text(rosbags_text: str) -> str:
    """Rewrite rosbags' serialized bag information in Jazzy's layout."""
    return "\n".join(block_yaml(jazzy_bag_information(yaml.safe_load(rosbags_text))))


class _McapStorage(McapWriter):
    """rosbags' MCAP writer plus Jazzy's channel metadata and metadata record."""

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        """Add a channel with ``offered_qos_profiles`` and ``topic_type_hash``."""
        del offered_qos_profiles  # rosbags' text; Jazzy's layout is written instead
        metadata = BytesIO()
        write_string(metadata, "offered_qos_profiles")
        write_string(metadata, _connection_qos_text(connection))
        write_string(metadata, "topic_type_hash")
        write_string(metadata, connection.digest)
        ext = cast(ConnectionExtRosbag2, connection.ext)
        self.channels.append(
            Channel(
                connection.id,
                connection.msgtype,
                connection.topic,
                ext.serialization_format,
                metadata.getvalue(),
            )
        )
        self.channel_stats[connection.id] = 0
        write_channel(self.chunk.bio, self.channels[-1], self.schemas)

    def close(self, version: int, metadata: str) -> None:
        """Finish the file, with the bag information in Jazzy's layout."""
        super().close(version, _jazzy_text(metadata))


class _Sqlite3Storage(Sqlite3Writer):
    """rosbags' sqlite3 writer with Jazzy's QoS text and metadata layout."""

    def __init__(self, path: Path, compression: Any) -> None:
        super().__init__(path, compression)
        self.cursor.execute("UPDATE schema SET ros_distro = ?", (ROS_DISTRO,))

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        """Add a topic row with the QoS text in Jazzy's layout."""
        del offered_qos_profiles
        super().add_connection(connection, _connection_qos_text(connection))

    def close(self, version: int, metadata: str) -> None:
        """Commit, with the bag information in Jazzy's layout."""
        super().close(version, _jazzy_text(metadata))


class _Writer(Writer):
    STORAGE_PLUGINS = {  # noqa: RUF012 - rosbags' own class attribute, overridden
        StoragePlugin.SQLITE3: _Sqlite3Storage,
        StoragePlugin.MCAP: _McapStorage,
    }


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
            self.path.rmdir()  # empty: rosbags creates the directory itself
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self._writer = _Writer(self.path, version=ROSBAG2_VERSION, storage_plugin=plugin)
        self._connections: dict[str, Connection] = {}
        self._counts: dict[str, int] = {}
        self._open = False
        try:
            self._writer.open()
        except WriterError as exc:
            raise BagWriteError(f"cannot create bag {self.path}: {exc}") from None
        except OSError as exc:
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
        return list(self._connections)

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(self._counts.values())

    def count(self, topic: str) -> int:
        """Messages written so far on ``topic``."""
        return self._counts.get(topic, 0)

    def add_topic(
        self,
        name: str,
        type_name: str,
        *,
        offered_qos: Iterable[QosProfile] = (),
        type_hash: str = "",
        serialization_format: str = "cdr",
        definition: MessageDefinition | None = None,
    ) -> None:
        """Add a topic; ``definition`` defaults to :func:`find_message_definition`.

        ``type_hash`` (RIHS01) defaults to the hash of the definition found.
        """
        if not self._open:
            raise BagWriteError(f"bag {self.path} is closed")
        if name in self._connections:
            raise BagWriteError(f"topic {name} is already in bag {self.path}")
        if definition is None:
            definition = find_message_definition(type_name, type_hash)
        type_hash = type_hash or definition.type_hash
        if not type_hash:
            raise BagWriteError(
                f"cannot add topic {name} to bag {self.path}: the type hash of {type_name} "
                "is not known"
            )
        try:
            connection = self._writer.add_connection(
                name,
                type_name,
                msgdef=definition.text,
                rihs01=type_hash,
                serialization_format=serialization_format,
                offered_qos_profiles=[to_rosbags_qos(q) for q in offered_qos],
            )
        except WriterError as exc:
            raise BagWriteError(f"cannot add topic {name} to bag {self.path}: {exc}") from None
        except (OSError, sqlite3.Error) as exc:
            raise self._error(exc, "writing") from None
        self._connections[name] = connection
        self._counts[name] = 0

    def write(self, topic: str, data: bytes, timestamp_ns: int) -> None:
        """Write one message of ``topic``: raw CDR ``data`` received at ``timestamp_ns``."""
        connection = self._connections.get(topic)
        if connection is None:
            raise BagWriteError(f"topic {topic} was not added to bag {self.path}")
        if not self._open:
            raise BagWriteError(f"bag {self.path} is closed")
        try:
            self._writer.write(connection, timestamp_ns, data)
        except (OSError, sqlite3.Error) as exc:
            raise self._error(exc, "writing") from None
        self._counts[topic] += 1

    def close(self) -> None:
        """Finalize the bag: index, summary and ``metadata.yaml``. Idempotent."""
        if not self._open:
            return
        try:
            self._writer.close()
            self._open = False
            _rewrite_metadata_yaml(self.path / "metadata.yaml")
        except (OSError, sqlite3.Error) as exc:
            raise self._error(exc, "finalizing") from None

    def abort(self) -> None:
        """Close the files without finalizing. Idempotent."""
        if self._open:
            self._open = False
            with contextlib.suppress(Exception):  # after a failure: best effort
                self._writer.abort()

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


def _rewrite_metadata_yaml(path: Path) -> None:
    """Rewrite rosbags' ``metadata.yaml`` in Jazzy's layout (atomically)."""
    info = yaml.safe_load(path.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
    text = "\n".join(block_yaml({"rosbag2_bagfile_information": jazzy_bag_information(info)}))
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(text + "\n", encoding="utf-8")
    tmp.replace(path)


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
        except (QosError, ValueError, KeyError) as exc:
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
                offered_qos=tuple(from_rosbags_qos(q) for q in ext.offered_qos_profiles),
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
