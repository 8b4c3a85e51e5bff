"""Bag storage and QoS text, without ROS: Jazzy's layout, round trips, every read error."""

from __future__ import annotations

import errno
import shutil
import sqlite3
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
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
# What Fast DDS reports for a discovered publisher: history and depth are not sent.
DISCOVERED = q.QosProfile(history=q.History.UNKNOWN, depth=0)
LATCHED = q.QosProfile(history=q.History.UNKNOWN, depth=0, durability=q.Durability.TRANSIENT_LOCAL)

# Jazzy's rosbag2 (qos.cpp, version 9) serializes a discovered volatile publisher so;
# rosbags' own test fixture for version 9 and recorded Jazzy bags show the same fields.
JAZZY_QOS_TEXT = """\
- history: unknown
  depth: 0
  reliability: reliable
  durability: volatile
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""

# Version ≤ 8 (Humble, Iron) wrote integers, in a string; a real Humble recording's text.
HUMBLE_QOS_TEXT = (
    "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n"
    "    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n"
    "    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n"
    "    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
)

# metadata.yaml as Jazzy's `ros2 bag record` writes it (key order, nesting, `~`, `""`).
JAZZY_METADATA = """\
rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 20000000
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  message_count: 3
  topics_with_message_count:
    - topic_metadata:
        name: /chatter
        type: std_msgs/msg/String
        serialization_format: cdr
        offered_qos_profiles:
          - history: unknown
            depth: 0
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: STRING_HASH
      message_count: 3
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - jazzy.mcap
  files:
    - path: jazzy.mcap
      starting_time:
        nanoseconds_since_epoch: 1700000000000000000
      duration:
        nanoseconds: 20000000
      message_count: 3
  custom_data: ~
  ros_distro: jazzy
""".replace("STRING_HASH", HASHES[STRING])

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


# --- QoS text ------------------------------------------------------------------------


def test_qos_yaml_is_jazzys_text() -> None:
    assert q.to_yaml([DISCOVERED]) == JAZZY_QOS_TEXT
    assert q.to_yaml([]) == "[]"
    assert q.from_yaml(JAZZY_QOS_TEXT) == [DISCOVERED]


def test_qos_reads_version_8_integers() -> None:
    assert q.from_yaml(HUMBLE_QOS_TEXT) == [DISCOVERED]
    assert q.from_yaml("") == []


@pytest.mark.parametrize(
    "profile",
    [
        q.QosProfile(),
        LATCHED,
        q.QosProfile(
            history=q.History.KEEP_ALL,
            depth=0,
            reliability=q.Reliability.BEST_EFFORT,
            deadline_ns=1_500_000_000,
            lifespan_ns=10 * 10**9,
            liveliness=q.Liveliness.MANUAL_BY_TOPIC,
            liveliness_lease_duration_ns=250_000_000,
            avoid_ros_namespace_conventions=True,
        ),
    ],
)
def test_qos_round_trip(profile: q.QosProfile) -> None:
    assert q.from_yaml(q.to_yaml([profile, q.QosProfile()])) == [profile, q.QosProfile()]
    assert q.from_dicts(q.to_dicts([profile])) == [profile]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("- history: keep_some\n  depth: 1", r"history: unknown name 'keep_some'"),
        ("{a: 1}", r"expected a list"),
        ("- history: keep_last\n  depth: 1", r"missing key 'reliability'"),
        ("- [1, 2]", r"expected a mapping"),
        ("- {history: 1, depth: -3}", r"depth: expected a non-negative integer"),
        ("- history: [", r"not valid YAML"),
    ],
)
def test_qos_bad_text_says_why(text: str, match: str) -> None:
    with pytest.raises(q.QosError, match=match):
        q.from_yaml(text)


def test_recorder_request_adapts_to_offers() -> None:
    reliable_latched = q.QosProfile(durability=q.Durability.TRANSIENT_LOCAL)
    best_effort = q.QosProfile(reliability=q.Reliability.BEST_EFFORT)
    req = q.adapt_request_to_offers([reliable_latched, reliable_latched], 100)
    assert (req.reliability, req.durability, req.history, req.depth) == (
        q.Reliability.RELIABLE,
        q.Durability.TRANSIENT_LOCAL,
        q.History.KEEP_LAST,
        100,
    )
    req = q.adapt_request_to_offers([reliable_latched, best_effort], 100)
    assert (req.reliability, req.durability) == (
        q.Reliability.BEST_EFFORT,
        q.Durability.VOLATILE,
    )
    assert q.adapt_request_to_offers([q.QosProfile(depth=5000)], 100).depth == 5000


def test_player_offer_adapts_to_recorded_offers() -> None:
    offer, agreed = q.adapt_offer_to_recorded_offers([LATCHED, LATCHED])
    assert agreed
    assert (offer.durability, offer.history, offer.depth) == (
        q.Durability.TRANSIENT_LOCAL,
        q.History.KEEP_LAST,
        q.DEFAULT_DEPTH,
    )
    offer, agreed = q.adapt_offer_to_recorded_offers([LATCHED, DISCOVERED])
    assert not agreed
    assert offer == q.QosProfile()
    assert q.adapt_offer_to_recorded_offers([]) == (q.QosProfile(), True)


@pytest.mark.parametrize(
    ("scalar", "text"),
    [
        ("", '""'),
        ("123", '"123"'),
        ("true", '"true"'),
        ("/a/b", "/a/b"),
        (None, "~"),
        ("a: b", '"a: b"'),
        ("x #y", '"x #y"'),
        (False, "false"),
        (-5, "-5"),
    ],
)
def test_yaml_scalars_read_back(scalar: Any, text: str) -> None:
    assert q.yaml_scalar(scalar) == text
    assert yaml.safe_load(f"k: {text}")["k"] == scalar


def test_block_yaml_reads_back() -> None:
    tree: dict[str, Any] = {
        "a": [{"b": {"c": [1, 2]}, "d": []}, "e", [3]],
        "f": {},
        "g": "",
        "h": None,
    }
    assert yaml.safe_load("\n".join(q.block_yaml(tree))) == tree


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


def test_metadata_yaml_is_jazzys_layout(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "jazzy") as w:
        w.add_topic("/chatter", STRING, offered_qos=[DISCOVERED], type_hash=HASHES[STRING])
        for i in range(3):
            w.write("/chatter", string(str(i)), T0 + 10_000_000 * i)
    assert (tmp_path / "jazzy" / "metadata.yaml").read_text() == JAZZY_METADATA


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


def test_mcap_channels_carry_qos_and_type_hash(tmp_path: Path) -> None:
    make_bag(tmp_path / "bag")
    with (tmp_path / "bag" / "bag.mcap").open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None
        channels = {c.topic: c for c in summary.channels.values()}
        assert channels["/chatter"].metadata == {
            "offered_qos_profiles": JAZZY_QOS_TEXT,
            "topic_type_hash": HASHES[STRING],
        }
        assert q.from_yaml(channels["/plan"].metadata["offered_qos_profiles"]) == [LATCHED]
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        stored = yaml.safe_load(meta["rosbag2"]["serialized_metadata"])
        assert (stored["version"], stored["ros_distro"], stored["message_count"]) == (
            9,
            "jazzy",
            41,
        )
        # An independent decoder reads every message from the stored schemas.
        decoded = [(c.topic, value(c.topic, m)) for _, c, _, m in reader.iter_decoded_messages()]
    assert len(decoded) == 41
    assert ("/chatter", "hello 7") in decoded
    assert ("/cmd", 0.5 * 19) in decoded
    assert ("/plan", "map") in decoded


def test_sqlite3_tables_are_jazzys(tmp_path: Path) -> None:
    make_bag(tmp_path / "bag", "sqlite3")
    con = sqlite3.connect(tmp_path / "bag" / "bag.db3")
    try:
        rows = con.execute(
            "SELECT name, type, offered_qos_profiles, type_description_hash FROM topics"
        ).fetchall()
        assert ("/chatter", STRING, JAZZY_QOS_TEXT, HASHES[STRING]) in rows
        assert con.execute("SELECT schema_version, ros_distro FROM schema").fetchall() == [
            (4, "jazzy")
        ]
        ((version, text),) = con.execute("SELECT metadata_version, metadata FROM metadata")
        assert version == 9
        assert yaml.safe_load(text)["topics_with_message_count"][0]["topic_metadata"][
            "offered_qos_profiles"
        ] == q.to_dicts([DISCOVERED])
        definitions = dict(
            con.execute("SELECT topic_type, encoded_message_definition FROM message_definitions")
        )
        assert "MSG: std_msgs/Header" in definitions[TWIST]
    finally:
        con.close()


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

    monkeypatch.setattr(w._writer, "write", full)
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
        assert bag.topics["/chatter"].offered_qos[0].durability == q.Durability.UNKNOWN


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
