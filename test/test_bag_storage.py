"""Bag storage without ROS: rosbag2's layout (against bags rosbag2 wrote), round trips,
the QoS adaptation rules, every read error."""

from __future__ import annotations

import errno
import re
import shutil
import sqlite3
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from wmr_tracking.bag import qos as q
from wmr_tracking.bag.storage import (
    BagReader,
    BagReadError,
    BagWriteError,
    BagWriter,
    DiskFullError,
    OutputPathError,
    check_output_path,
    find_message_definition,
    qos_yaml,
)

TS = get_typestore(Stores.ROS2_JAZZY)
STRING = "std_msgs/msg/String"
TWIST = "geometry_msgs/msg/TwistStamped"
PATH = "nav_msgs/msg/Path"
# What rclpy reports for these types on this machine (`topic_type_hash`).
HASHES = {
    STRING: "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    PATH: "RIHS01_1957a5bb3cee5da65c4e52e52b65a93df227efce4c20f8458b36e73066ca334b",
    TWIST: TS.hash_rihs01(TWIST),
}
RIHS01 = re.compile(r"^RIHS01_[0-9a-f]{64}$")
# What Fast DDS reports for a discovered publisher: history and depth are not sent.
DISCOVERED = q.DEFAULT_QOS._replace(history=QosHistory.UNKNOWN, depth=0)
LATCHED = DISCOVERED._replace(durability=QosDurability.TRANSIENT_LOCAL)


# Bags that rosbag2 itself wrote: ros2/rosbag2, branch jazzy, commit 64717ee8, directory
# rosbag2_tests/resources/ (Apache-2.0; SOURCE.md there). Metadata version 8 (and 7 for
# cdr_test); Jazzy writes version 9, whose differences the layout tests state.
ROSBAG2 = Path(__file__).resolve().parent / "fixtures" / "rosbag2"
"""A copy of shared/fixtures/rosbag2 (96 KiB, with its SOURCE.md), so a clone anywhere tests."""
REAL_MCAP = ROSBAG2 / "mcap" / "bag_with_topics_and_service_events"
REAL_SQLITE3 = ROSBAG2 / "sqlite3" / "bag_with_topics_and_service_events"
REAL_CDR_TEST = ROSBAG2 / "mcap" / "cdr_test"
REAL_BAGS = {"mcap": REAL_MCAP, "sqlite3": REAL_SQLITE3}

T0 = 1_700_000_000_000_000_000


def cdr(type_name: str, **fields: Any) -> bytes:
    return bytes(TS.serialize_cdr(TS.types[type_name](**fields), type_name))


def string(text: str) -> bytes:
    return cdr(STRING, data=text)


def twist(i: int) -> bytes:
    header = TS.types["std_msgs/msg/Header"](
        stamp=TS.types["builtin_interfaces/msg/Time"](sec=i, nanosec=7 * i), frame_id="base"
    )
    vec = TS.types["geometry_msgs/msg/Vector3"]
    body = TS.types["geometry_msgs/msg/Twist"](
        linear=vec(x=0.5 * i, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=-0.25 * i)
    )
    return cdr(TWIST, header=header, twist=body)


def make_bag(path: Path, storage: str = "mcap", n: int = 20) -> dict[str, list[tuple[int, Any]]]:
    """A bag with String, TwistStamped (written out of time order) and one latched Path."""
    sent: dict[str, list[tuple[int, Any]]] = {"/chatter": [], "/cmd": [], "/plan": []}
    with BagWriter(path, storage) as w:
        w.add_topic("/chatter", STRING, offered_qos=[DISCOVERED], type_hash=HASHES[STRING])
        w.add_topic("/cmd", TWIST, offered_qos=[DISCOVERED, DISCOVERED], type_hash=HASHES[TWIST])
        w.add_topic("/plan", PATH, offered_qos=[LATCHED], type_hash=HASHES[PATH])
        w.write(
            "/plan",
            cdr(
                PATH,
                header=TS.types["std_msgs/msg/Header"](
                    stamp=TS.types["builtin_interfaces/msg/Time"](sec=1, nanosec=2), frame_id="map"
                ),
                poses=[],
            ),
            T0,
        )
        sent["/plan"].append((T0, "map"))
        for i in reversed(range(n)):
            t = T0 + 1_000_000 * (i + 1)
            w.write("/chatter", string(f"hello {i}"), t)
            w.write("/cmd", twist(i), t + 500)
            sent["/chatter"].append((t, f"hello {i}"))
            sent["/cmd"].append((t + 500, 0.5 * i))
    for values in sent.values():
        values.sort()
    return sent


def value(topic: str, msg: Any) -> Any:
    if topic == "/chatter":
        return msg.data
    if topic == "/cmd":
        return msg.twist.linear.x
    return msg.header.frame_id


# --- QoS: the adaptation rules, and what bags rosbag2 wrote say ---------------------

EXOTIC = Qos(
    history=QosHistory.KEEP_ALL,
    depth=0,
    reliability=QosReliability.BEST_EFFORT,
    durability=QosDurability.VOLATILE,
    deadline=QosTime(1, 500_000_000),
    lifespan=QosTime(10, 0),
    liveliness=QosLiveliness.MANUAL_BY_TOPIC,
    liveliness_lease_duration=QosTime(0, 250_000_000),
    avoid_ros_namespace_conventions=True,
)


@pytest.mark.parametrize(
    ("bag", "expected"),
    [
        # Version 8: integers in a string. The topics' publishers were volatile, the
        # service event publishers transient local; history is not discovered.
        (
            REAL_MCAP,
            {"/test_topic1": (DISCOVERED,), "/test_service1/_service_event": (LATCHED,)},
        ),
        (
            REAL_SQLITE3,
            {"/test_topic2": (DISCOVERED,), "/test_service2/_service_event": (LATCHED,)},
        ),
        # Version 7, recorded before rmw reported infinite durations: zeros, depth known.
        (
            REAL_CDR_TEST,
            {
                "/test_topic": (
                    LATCHED._replace(
                        depth=3,
                        deadline=QosTime(0, 0),
                        lifespan=QosTime(0, 0),
                        liveliness_lease_duration=QosTime(0, 0),
                    ),
                )
            },
        ),
    ],
    ids=["mcap-v8", "sqlite3-v8", "mcap-v7"],
)
def test_bags_rosbag2_wrote_are_read(bag: Path, expected: dict[str, tuple[Qos, ...]]) -> None:
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]
    }
    with BagReader(bag) as reader:
        for topic, profiles in expected.items():
            assert reader.topics[topic].offered_qos == profiles
        assert {t: i.message_count for t, i in reader.topics.items()} == counts
        messages = list(reader.messages())
    assert len(messages) == meta["message_count"] == sum(counts.values())
    assert [m.timestamp_ns for m in messages] == sorted(m.timestamp_ns for m in messages)
    assert messages[0].timestamp_ns == meta["starting_time"]["nanoseconds_since_epoch"]
    assert messages[-1].timestamp_ns - messages[0].timestamp_ns == meta["duration"]["nanoseconds"]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_qos_round_trip(tmp_path: Path, storage: str) -> None:
    profiles = {
        "/default": (q.DEFAULT_QOS,),
        "/latched": (LATCHED,),
        "/exotic": (EXOTIC, q.DEFAULT_QOS),
        "/none": (),
    }
    with BagWriter(tmp_path / "bag", storage) as w:
        for topic, offered in profiles.items():
            w.add_topic(topic, STRING, offered_qos=offered)
    with BagReader(tmp_path / "bag") as bag:
        assert {t: i.offered_qos for t, i in bag.topics.items()} == profiles
    # The storage file's QoS text says what metadata.yaml says; in sqlite3 rosbags'
    # Writer wrote that text, so this also checks our use of its dump_qos_v9.
    if storage == "mcap":
        with (tmp_path / "bag" / "bag.mcap").open("rb") as f:
            summary = make_reader(f).get_summary()
        assert summary is not None
        texts = {c.topic: c.metadata["offered_qos_profiles"] for c in summary.channels.values()}
    else:
        con = sqlite3.connect(tmp_path / "bag" / "bag.db3")
        texts = dict(con.execute("SELECT name, offered_qos_profiles FROM topics"))
        con.close()
    listed = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
        for t in metadata_yaml(tmp_path / "bag")["topics_with_message_count"]
    }
    assert {t: yaml.safe_load(text) for t, text in texts.items()} == listed
    assert listed["/exotic"][0] == {
        "history": "keep_all",
        "depth": 0,
        "reliability": "best_effort",
        "durability": "volatile",
        "deadline": {"sec": 1, "nsec": 500_000_000},
        "lifespan": {"sec": 10, "nsec": 0},
        "liveliness": "manual_by_topic",
        "liveliness_lease_duration": {"sec": 0, "nsec": 250_000_000},
        "avoid_ros_namespace_conventions": True,
    }
    assert (texts["/none"], listed["/none"]) == ("[]", [])


def test_recorder_request_adapts_to_offers() -> None:
    reliable_latched = q.DEFAULT_QOS._replace(durability=QosDurability.TRANSIENT_LOCAL)
    best_effort = q.DEFAULT_QOS._replace(reliability=QosReliability.BEST_EFFORT)
    req = q.adapt_request_to_offers([reliable_latched, reliable_latched], 100)
    assert req == q.DEFAULT_QOS._replace(depth=100, durability=QosDurability.TRANSIENT_LOCAL)
    req = q.adapt_request_to_offers([reliable_latched, best_effort], 100)
    assert (req.reliability, req.durability, req.history, req.depth) == (
        QosReliability.BEST_EFFORT,
        QosDurability.VOLATILE,
        QosHistory.KEEP_LAST,
        100,
    )
    # The offers' deadline and liveliness are not requested: every publisher matches.
    assert q.adapt_request_to_offers([EXOTIC], 7) == q.DEFAULT_QOS._replace(
        depth=7, reliability=QosReliability.BEST_EFFORT
    )
    assert q.adapt_request_to_offers([q.DEFAULT_QOS._replace(depth=5000)], 100).depth == 5000
    assert q.adapt_request_to_offers([], 100).reliability == QosReliability.BEST_EFFORT


def test_player_offer_adapts_to_recorded_offers() -> None:
    offer, agreed = q.adapt_offer_to_recorded_offers([LATCHED, LATCHED])
    assert agreed
    assert offer == LATCHED._replace(history=QosHistory.KEEP_LAST, depth=q.DEFAULT_DEPTH)
    offer, agreed = q.adapt_offer_to_recorded_offers(
        [EXOTIC._replace(history=QosHistory.KEEP_LAST, depth=50)]
    )
    assert agreed
    assert offer == EXOTIC._replace(history=QosHistory.KEEP_LAST, depth=50)
    # Lifespan and history do not decide matching; durability does.
    assert q.adapt_offer_to_recorded_offers([LATCHED, LATCHED._replace(lifespan=QosTime(1, 0))])[1]
    offer, agreed = q.adapt_offer_to_recorded_offers([LATCHED, DISCOVERED])
    assert not agreed
    assert offer == q.DEFAULT_QOS
    assert q.adapt_offer_to_recorded_offers([]) == (q.DEFAULT_QOS, True)


# --- the layout, compared with bags rosbag2 wrote --------------------------------------

POLICIES = {
    "history": QosHistory,
    "reliability": QosReliability,
    "durability": QosDurability,
    "liveliness": QosLiveliness,
}


def qos_as_version_9(text: str) -> list[dict[str, Any]]:
    """A version ≤ 8 ``offered_qos_profiles`` string as version 9 writes it.

    What changed in version 9 (rosbag2's yaml.hpp; e.g. ros2/rosbag2, file
    rosbag2_tests/resources/mcap/bag_with_topics_and_service_events_and_action/metadata.yaml
    at commit 92b5beb7, a version-9 bag rosbag2 wrote on rolling): the list is YAML
    itself, not a string, and the four policies are rmw's lower-case names, not integers.
    """
    profiles: list[dict[str, Any]] = yaml.safe_load(text)
    return [
        {k: POLICIES[k](v).name.lower() if k in POLICIES else v for k, v in p.items()}
        for p in profiles
    ]


def information_as_version_9(info: dict[str, Any]) -> dict[str, Any]:
    """Version-8 bag information with its QoS strings as version 9 writes them."""
    for entry in info["topics_with_message_count"]:
        meta = entry["topic_metadata"]
        meta["offered_qos_profiles"] = qos_as_version_9(meta["offered_qos_profiles"])
    return info


def shape(node: Any) -> Any:
    """The layout of a parsed YAML tree: keys in order, the types of the values."""
    if isinstance(node, dict):
        return [(key, shape(value)) for key, value in node.items()]
    if isinstance(node, list):
        return ("list", sorted({repr(shape(item)) for item in node}))
    return type(node).__name__


def metadata_yaml(bag: Path) -> dict[str, Any]:
    info: dict[str, Any] = yaml.safe_load((bag / "metadata.yaml").read_text())
    assert list(info) == ["rosbag2_bagfile_information"]
    return dict(info["rosbag2_bagfile_information"])


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_metadata_yaml_has_rosbag2s_layout(tmp_path: Path, storage: str) -> None:
    make_bag(tmp_path / "bag", storage)
    ours = metadata_yaml(tmp_path / "bag")
    real = information_as_version_9(metadata_yaml(REAL_BAGS[storage]))
    # Keys, their order and nesting, and the types of the values, all the way down.
    assert shape(ours) == shape(real)
    assert shape(real)[-1] == ("ros_distro", "str")  # also written by version 8 on jazzy
    assert (real["version"], real["ros_distro"]) == (8, "")  # $ROS_DISTRO was not set
    # The QoS of publishers alike (reliable, volatile, history unknown) reads the same.
    (real_qos,) = next(
        t["topic_metadata"]["offered_qos_profiles"]
        for t in real["topics_with_message_count"]
        if t["topic_metadata"]["name"] == "/test_topic1"
    )
    (chatter,) = ours["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"]
    assert chatter == real_qos
    # And the values of ours.
    name = f"bag.{'mcap' if storage == 'mcap' else 'db3'}"
    expected = {
        "version": 9,
        "storage_identifier": storage,
        "duration": {"nanoseconds": 20_000_500},
        "starting_time": {"nanoseconds_since_epoch": T0},
        "message_count": 41,
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [name],
        "files": [
            {
                "path": name,
                "starting_time": {"nanoseconds_since_epoch": T0},
                "duration": {"nanoseconds": 20_000_500},
                "message_count": 41,
            }
        ],
        "custom_data": None,
        "ros_distro": "jazzy",
    }
    assert {k: ours[k] for k in expected} == expected
    assert [
        (
            t["topic_metadata"]["name"],
            t["message_count"],
            t["topic_metadata"]["type_description_hash"],
        )
        for t in ours["topics_with_message_count"]
    ] == [("/chatter", 20, HASHES[STRING]), ("/cmd", 20, HASHES[TWIST]), ("/plan", 1, HASHES[PATH])]


def mcap_layout(path: Path) -> dict[str, Any]:
    """What a reader of an MCAP file sees of its layout (independent of rosbags)."""
    with path.open("rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        assert summary is not None
        records = [(m.name, m.metadata) for m in reader.iter_metadata()]
        messages = list(reader.iter_messages())
    channels = list(summary.channels.values())
    return {
        "profile": header.profile,
        "schema encodings": {s.encoding for s in summary.schemas.values()},
        "message encodings": {c.message_encoding for c in channels},
        "channel metadata keys": {frozenset(c.metadata) for c in channels},
        "type hashes": all(RIHS01.match(c.metadata["topic_type_hash"]) for c in channels),
        "chunk compression": {i.compression for i in summary.chunk_indexes},
        "metadata records": {(name, frozenset(data)) for name, data in records},
        "log time is publish time": all(m.log_time == m.publish_time for _, _, m in messages),
        "sequence": {m.sequence for _, _, m in messages},
        "qos": {c.topic: c.metadata["offered_qos_profiles"] for c in channels},
        "topics": {
            c.topic: (summary.schemas[c.schema_id].name, c.metadata["topic_type_hash"])
            for c in channels
        },
        "information": yaml.safe_load(records[-1][1]["serialized_metadata"]),
    }


def test_mcap_summary_has_rosbag2s_layout(tmp_path: Path) -> None:
    make_bag(tmp_path / "bag")
    ours = mcap_layout(tmp_path / "bag" / "bag.mcap")
    real = mcap_layout(REAL_MCAP / "bag_with_topics_and_service_events.mcap")
    same = [
        "profile",
        "schema encodings",
        "message encodings",
        "channel metadata keys",
        "type hashes",
        "chunk compression",
        "metadata records",
        "log time is publish time",
        "sequence",
    ]
    assert {k: ours[k] for k in same} == {k: real[k] for k in same}
    assert ours["profile"] == "ros2"
    assert ours["schema encodings"] == {"ros2msg"}
    assert ours["message encodings"] == {"cdr"}
    assert ours["channel metadata keys"] == {frozenset({"offered_qos_profiles", "topic_type_hash"})}
    assert ours["metadata records"] == {("rosbag2", frozenset({"serialized_metadata"}))}
    assert ours["topics"] == {
        "/chatter": (STRING, HASHES[STRING]),
        "/cmd": (TWIST, HASHES[TWIST]),
        "/plan": (PATH, HASHES[PATH]),
    }
    # A channel's QoS text: YAML of the same list (names from version 9 on).
    assert shape(yaml.safe_load(ours["qos"]["/chatter"])) == shape(
        qos_as_version_9(real["qos"]["/test_topic1"])
    )
    assert yaml.safe_load(ours["qos"]["/chatter"]) == qos_as_version_9(real["qos"]["/test_topic1"])
    assert yaml.safe_load(ours["qos"]["/plan"]) == qos_as_version_9(
        real["qos"]["/test_service1/_service_event"]
    )
    # The stored bag information is metadata.yaml's, in both (that bag's file was renamed
    # after it was recorded: only the file names differ there).
    assert ours["information"] == metadata_yaml(tmp_path / "bag")
    renamed = ("relative_file_paths", "files")
    stored = {k: v for k, v in real["information"].items() if k not in renamed}
    listed = {k: v for k, v in metadata_yaml(REAL_MCAP).items() if k not in renamed}
    assert stored == listed
    assert len(stored) == len(ours["information"]) - len(renamed)


def test_mcap_is_decoded_by_an_independent_reader(tmp_path: Path) -> None:
    make_bag(tmp_path / "bag")
    with (tmp_path / "bag" / "bag.mcap").open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = [(c.topic, value(c.topic, m)) for _, c, _, m in reader.iter_decoded_messages()]
    assert len(decoded) == 41
    assert ("/chatter", "hello 7") in decoded
    assert ("/cmd", 0.5 * 19) in decoded
    assert ("/plan", "map") in decoded


def sqlite3_layout(path: Path) -> dict[str, Any]:
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        tables = [n for (n,) in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")]
        return {
            "columns": {
                t: [row[1:] for row in con.execute(f"PRAGMA table_info({t})")] for t in tables
            },
            "indexes": sorted(
                con.execute("SELECT name, tbl_name FROM sqlite_master WHERE type = 'index'")
            ),
            "schema": con.execute("SELECT schema_version, ros_distro FROM schema").fetchall(),
            "metadata": con.execute("SELECT metadata_version, metadata FROM metadata").fetchall(),
            "topics": {
                name: (qos, type_hash)
                for name, qos, type_hash in con.execute(
                    "SELECT name, offered_qos_profiles, type_description_hash FROM topics"
                )
            },
            "definitions": dict(
                con.execute("SELECT topic_type, encoding FROM message_definitions")
            ),
            "twist definition": con.execute(
                "SELECT encoded_message_definition FROM message_definitions WHERE topic_type = ?",
                (TWIST,),
            ).fetchall(),
        }
    finally:
        con.close()


def test_sqlite3_tables_have_rosbag2s_layout(tmp_path: Path) -> None:
    make_bag(tmp_path / "bag", "sqlite3")
    ours = sqlite3_layout(tmp_path / "bag" / "bag.db3")
    real = sqlite3_layout(REAL_SQLITE3 / "bag_with_topics_and_service_events.db3")
    assert ours["columns"] == real["columns"]  # names, types, NOT NULL, keys
    assert ours["indexes"] == real["indexes"] == [("timestamp_idx", "messages")]
    assert ours["schema"] == [(4, "jazzy")]
    assert real["schema"] == [(4, "")]  # rosbag2 writes $ROS_DISTRO, unset in that run
    # The bag information: metadata.yaml's, version 9 (rosbag2 also wrote one at open).
    ((version, text),) = ours["metadata"]
    assert version == 9
    assert yaml.safe_load(text) == metadata_yaml(tmp_path / "bag")
    assert {v for v, _ in real["metadata"]} == {8}
    # The QoS text of a topic: rosbags' YAML of the list (mapping order is free in YAML).
    qos, type_hash = ours["topics"]["/chatter"]
    assert type_hash == HASHES[STRING]
    assert yaml.safe_load(qos) == qos_as_version_9(real["topics"]["/test_topic1"][0])
    assert yaml.safe_load(qos) == yaml.safe_load(qos_yaml([DISCOVERED]))
    assert set(ours["definitions"].values()) == set(real["definitions"].values()) == {"ros2msg"}
    assert "MSG: std_msgs/Header" in ours["twist definition"][0][0]


# --- writing and reading -------------------------------------------------------------


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_round_trip(tmp_path: Path, storage: str) -> None:
    sent = make_bag(tmp_path / "bag", storage)
    with BagReader(tmp_path / "bag") as bag:
        assert bag.storage_id == storage
        assert bag.message_count == 41
        assert (bag.start_ns, bag.end_ns) == (T0, T0 + 20_000_500)
        assert {t: (i.type, i.message_count, i.type_hash) for t, i in bag.topics.items()} == {
            "/chatter": (STRING, 20, HASHES[STRING]),
            "/cmd": (TWIST, 20, HASHES[TWIST]),
            "/plan": (PATH, 1, HASHES[PATH]),
        }
        assert bag.topics["/plan"].offered_qos == (LATCHED,)
        assert bag.topics["/cmd"].offered_qos == (DISCOVERED, DISCOVERED)
        assert all(i.serialization_format == "cdr" for i in bag.topics.values())
        messages = list(bag.messages())
        assert [m.timestamp_ns for m in messages] == sorted(m.timestamp_ns for m in messages)
        got: dict[str, list[tuple[int, Any]]] = {t: [] for t in sent}
        for m in messages:
            msg = TS.deserialize_cdr(m.data, bag.topics[m.topic].type)
            got[m.topic].append((m.timestamp_ns, value(m.topic, msg)))
        assert got == sent
        assert {m.topic for m in bag.messages(["/plan"])} == {"/plan"}


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_rosbags_reads_it_as_version_9(tmp_path: Path, storage: str) -> None:
    make_bag(tmp_path / "bag", storage)
    with Reader(tmp_path / "bag") as reader:
        assert reader.ros_distro == "jazzy"
        assert {c.topic: c.digest for c in reader.connections} == {
            "/chatter": HASHES[STRING],
            "/cmd": HASHES[TWIST],
            "/plan": HASHES[PATH],
        }
        assert reader.message_count == 41
    info = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())
    assert info["rosbag2_bagfile_information"]["version"] == 9


def test_message_definitions(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    twist_def = find_message_definition(TWIST, HASHES[TWIST])
    assert twist_def.encoding == "ros2msg"
    assert twist_def.text.startswith("std_msgs/Header header\ngeometry_msgs/Twist twist\n")
    assert "MSG: geometry_msgs/Vector3" in twist_def.text
    # A hash that no definition has, or a type nobody knows: the empty definition.
    assert find_message_definition(TWIST, "RIHS01_" + "0" * 64).text == ""
    assert find_message_definition("nobody_msgs/msg/Nothing").text == ""
    # A type only the ament index knows (a package of our own), with its dependencies.
    share = tmp_path / "share" / "wmr_test_msgs" / "msg"
    share.mkdir(parents=True)
    (share / "Probe.msg").write_text("std_msgs/Header header\nint32[] counts\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{tmp_path}:{sys.prefix}")
    probe = find_message_definition("wmr_test_msgs/msg/Probe")
    assert probe.text.startswith("std_msgs/Header header\nint32[] counts\n")
    assert "MSG: builtin_interfaces/Time" in probe.text


# --- writing errors ------------------------------------------------------------------


def test_output_path_must_be_new_or_empty(tmp_path: Path) -> None:
    make_bag(tmp_path / "old")
    before = {p: p.read_bytes() for p in (tmp_path / "old").iterdir()}
    with pytest.raises(OutputPathError, match=r"exists and is not empty; not overwriting"):
        BagWriter(tmp_path / "old")
    assert {p: p.read_bytes() for p in (tmp_path / "old").iterdir()} == before
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputPathError, match=r"exists and is not a directory"):
        check_output_path(tmp_path / "file")
    (tmp_path / "empty").mkdir()
    assert check_output_path(tmp_path / "empty") == tmp_path / "empty"
    make_bag(tmp_path / "empty", n=1)
    with BagReader(tmp_path / "empty") as bag:
        assert bag.message_count == 3


def test_writer_misuse(tmp_path: Path) -> None:
    with pytest.raises(BagWriteError, match=r"unknown storage 'rosbag1'"):
        BagWriter(tmp_path / "x", "rosbag1")
    with BagWriter(tmp_path / "bag") as w:
        w.add_topic("/a", STRING)
        with pytest.raises(BagWriteError, match=r"topic /a is already in bag"):
            w.add_topic("/a", STRING)
        with pytest.raises(BagWriteError, match=r"topic /b was not added"):
            w.write("/b", string("x"), 1)
        w.write("/a", string("x"), 1)
        assert (w.message_count, w.count("/a")) == (1, 1)
    with pytest.raises(BagWriteError, match=r"is closed"):
        w.write("/a", string("y"), 2)


def test_disk_full_is_reported_and_aborts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    w = BagWriter(tmp_path / "bag")
    w.add_topic("/a", STRING)

    def full(*args: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(w._storage, "write", full)
    with pytest.raises(
        DiskFullError, match=r"^no space left on device while writing bag .*incomplete$"
    ):
        w.write("/a", string("x"), 1)
    with pytest.raises(BagWriteError, match=r"is closed"):
        w.write("/a", string("x"), 2)
    assert not (tmp_path / "bag" / "metadata.yaml").exists()


# --- reading errors ------------------------------------------------------------------


def corrupt(path: Path, how: str) -> None:
    if how == "truncated":
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif how == "bad magic":
        path.write_bytes(b"GARBAGE!" + path.read_bytes()[8:])
    elif how == "empty":
        path.write_bytes(b"")


@pytest.mark.parametrize(
    ("storage", "how", "match"),
    [
        ("mcap", "truncated", r"is truncated: the MCAP file ends without its footer"),
        ("mcap", "bad magic", r"is not an MCAP file \(bad magic"),
        ("mcap", "empty", r"bag\.mcap is empty"),
        ("sqlite3", "truncated", r"cannot read bag .*malformed"),
        ("sqlite3", "bad magic", r"is not an sqlite3 database"),
    ],
)
def test_damaged_storage_file_says_why(tmp_path: Path, storage: str, how: str, match: str) -> None:
    make_bag(tmp_path / "bag", storage)
    corrupt(next((tmp_path / "bag").glob("bag.*")), how)
    with pytest.raises(BagReadError, match=match):
        BagReader(tmp_path / "bag")


def test_corrupt_chunk_is_caught_while_reading(tmp_path: Path) -> None:
    make_bag(tmp_path / "bag")
    mcap = tmp_path / "bag" / "bag.mcap"
    data = bytearray(mcap.read_bytes())
    first = data.index(b"hello")  # inside the (uncompressed) chunk: break a record length
    data[first - 40 : first - 24] = b"\xff" * 16
    mcap.write_bytes(bytes(data))
    with BagReader(tmp_path / "bag") as bag, pytest.raises(BagReadError, match=r"is corrupt"):
        list(bag.messages())


def write_metadata(bag: Path, text: str) -> None:
    (bag / "metadata.yaml").write_text(text)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda t: "rosbag2_bagfile_information: [unclosed", r"metadata\.yaml is not YAML"),
        (lambda t: "something_else: 1\n", r"is not rosbag2 metadata \(missing or bad"),
        (lambda t: t.replace("version: 9", "version: 11"), r"rosbag2 version 11 is newer"),
        (lambda t: t.replace("- bag.mcap", "- other.mcap"), r"storage file missing: .*other\.mcap"),
        (
            lambda t: t.replace("topics_with_message_count:", "topics:"),
            r"cannot read bag .*metadata key is missing .*topics_with_message_count",
        ),
    ],
)
def test_bad_metadata_says_why(tmp_path: Path, edit: Any, match: str) -> None:
    make_bag(tmp_path / "bag")
    write_metadata(tmp_path / "bag", edit((tmp_path / "bag" / "metadata.yaml").read_text()))
    with pytest.raises(BagReadError, match=match):
        BagReader(tmp_path / "bag")


def test_unknown_qos_names_read_as_unknown(tmp_path: Path) -> None:
    # As in Jazzy (rmw_qos_*_from_str): an unknown name is UNKNOWN, not an error.
    make_bag(tmp_path / "bag")
    meta = (tmp_path / "bag" / "metadata.yaml").read_text()
    write_metadata(tmp_path / "bag", meta.replace("durability: volatile", "durability: sticky", 1))
    with BagReader(tmp_path / "bag") as bag:
        assert bag.topics["/chatter"].offered_qos[0].durability == QosDurability.UNKNOWN


def test_not_a_bag_says_why(tmp_path: Path) -> None:
    with pytest.raises(BagReadError, match=r"bag .*nowhere does not exist"):
        BagReader(tmp_path / "nowhere")
    (tmp_path / "dir").mkdir()
    with pytest.raises(BagReadError, match=r"has no metadata\.yaml"):
        BagReader(tmp_path / "dir")
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(BagReadError, match=r"expected a bag directory, an \.mcap or a \.db3"):
        BagReader(tmp_path / "notes.txt")


def test_a_single_mcap_file_is_readable(tmp_path: Path) -> None:
    make_bag(tmp_path / "bag")
    alone = tmp_path / "alone.mcap"
    shutil.copy(tmp_path / "bag" / "bag.mcap", alone)
    with BagReader(alone) as bag:
        assert bag.topics["/plan"].offered_qos == (LATCHED,)
        assert len(list(bag.messages())) == 41
