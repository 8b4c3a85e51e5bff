"""A Foxglove WebSocket client written from the published protocol, not from the SDK.

The protocol (the spec of the foxglove/ws-protocol repository): the client offers a
subprotocol; the server sends JSON text frames (``serverInfo``, ``advertise`` with each
channel's id, topic, encoding, schemaName, schemaEncoding and schema); the client sends
``{"op": "subscribe", "subscriptions": [{"id", "channelId"}]}``; the server answers each
message in a binary frame: opcode 0x01, subscription id (u32 LE), log time (u64 LE, ns),
payload. foxglove-sdk 0.30 accepts the ``foxglove.sdk.v1`` subprotocol, the ws-protocol
client of npm asks for ``foxglove.websocket.v1``: this one offers both.

Decoding is the client's own too: ``cdr`` payloads with the advertised ``ros2msg`` schema
through rosbags, ``protobuf`` ones with a wire-format reader driven by the advertised
FileDescriptorSet (no protobuf package).
"""

from __future__ import annotations

import base64
import json
import re
import struct
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from websockets.sync.client import ClientConnection, connect

SUBPROTOCOLS = ("foxglove.websocket.v1", "foxglove.sdk.v1")
MESSAGE_DATA = 0x01


# --- protobuf, from the wire format and the descriptors ------------------------------


def _varint(data: bytes, pos: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = data[pos]
        pos += 1
        value |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return value, pos
        shift += 7


def wire_fields(data: bytes) -> list[tuple[int, int, Any]]:
    """(field number, wire type, raw value) of a protobuf message, in order."""
    out: list[tuple[int, int, Any]] = []
    pos = 0
    while pos < len(data):
        key, pos = _varint(data, pos)
        number, wire = key >> 3, key & 7
        value: Any
        if wire == 0:
            value, pos = _varint(data, pos)
        elif wire == 1:
            value, pos = data[pos : pos + 8], pos + 8
        elif wire == 2:
            n, pos = _varint(data, pos)
            value, pos = data[pos : pos + n], pos + n
        elif wire == 5:
            value, pos = data[pos : pos + 4], pos + 4
        else:
            raise ValueError(f"protobuf wire type {wire} not supported")
        out.append((number, wire, value))
    return out


@dataclass
class ProtoField:
    name: str
    number: int
    type: int  # FieldDescriptorProto.Type: 1 double, 3 int64, 5 int32, 9 string, 11 message, ...
    type_name: str
    repeated: bool


def descriptors(file_descriptor_set: bytes) -> dict[str, list[ProtoField]]:
    """Every message type of a FileDescriptorSet: full name -> its fields."""
    types: dict[str, list[ProtoField]] = {}

    def message(package: str, data: bytes) -> None:
        name, fields = "", []
        nested = []
        for number, _, value in wire_fields(data):
            if number == 1:
                name = value.decode()
            elif number == 2:
                f: dict[int, Any] = {n: v for n, _, v in wire_fields(value)}
                fields.append(
                    ProtoField(
                        f[1].decode(), f[3], f[5], f.get(6, b"").decode().lstrip("."), f.get(4) == 3
                    )
                )
            elif number == 3:
                nested.append(value)
        full = f"{package}.{name}" if package else name
        types[full] = fields
        for inner in nested:
            message(full, inner)

    for number, _, file_bytes in wire_fields(file_descriptor_set):
        if number != 1:
            continue
        parts = wire_fields(file_bytes)
        package = next((v.decode() for n, _, v in parts if n == 2), "")
        for n, _, v in parts:
            if n == 4:
                message(package, v)
    return types


def decode_protobuf(types: dict[str, list[ProtoField]], name: str, data: bytes) -> dict[str, Any]:
    """A protobuf message of type ``name`` as a dict (unset fields absent)."""
    by_number = {f.number: f for f in types[name]}
    out: dict[str, Any] = {}
    for number, wire, raw in wire_fields(data):
        f = by_number.get(number)
        if f is None:
            continue
        if f.type == 1:
            value: Any = struct.unpack("<d", raw)[0]
        elif f.type == 2:
            value = struct.unpack("<f", raw)[0]
        elif f.type == 9:
            value = raw.decode()
        elif f.type == 11:
            value = decode_protobuf(types, f.type_name, raw)
        elif f.type in (3, 4, 5, 13, 14) and wire == 0:
            value = raw - (1 << 64) if f.type in (3, 5) and raw >= 1 << 63 else raw
        elif f.type == 8:
            value = bool(raw)
        else:
            value = raw
        if f.repeated:
            out.setdefault(f.name, []).append(value)
        else:
            out[f.name] = value
    return out


# --- the client ------------------------------------------------------------------------


@dataclass
class Channel:
    id: int
    topic: str
    encoding: str
    schema_name: str
    schema_encoding: str
    schema: str


@dataclass
class FoxgloveClient:
    """One connection: the server's info, the advertised channels, what arrived."""

    url: str
    connection: ClientConnection | None = None
    server_info: dict[str, Any] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    subscribed: dict[int, int] = field(default_factory=dict)
    """subscription id -> channel id."""
    received: dict[str, list[tuple[int, bytes]]] = field(default_factory=dict)
    """topic -> [(log time [ns], payload)]."""
    log: list[str] = field(default_factory=list)
    """What a failing test shows: status messages, unadvertised channels, stray data."""
    _next_subscription: int = 1
    _stack: ExitStack = field(default_factory=ExitStack)

    def connect(self, timeout: float) -> None:
        """Connect, retrying until ``timeout`` [s] passes (the server may still be starting)."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                self.connection = self._stack.enter_context(
                    connect(
                        self.url, subprotocols=list(SUBPROTOCOLS), open_timeout=5.0,  # type: ignore[arg-type]
                        max_size=None,
                        # no keepalive pings: on a loaded machine the server's pong queues
                        # behind the data this client has not read yet, past websockets'
                        # 20 s ping timeout (seen at load 5); the tests keep their own deadlines
                        ping_interval=None,
                    )
                )  # fmt: skip
                return
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)

    @property
    def subprotocol(self) -> str | None:
        assert self.connection is not None
        return self.connection.subprotocol

    def _handle(self, frame: str | bytes) -> None:
        if isinstance(frame, str):
            doc = json.loads(frame)
            if doc.get("op") == "serverInfo":
                self.server_info = doc
            elif doc.get("op") == "advertise":
                for c in doc["channels"]:
                    self.channels[c["id"]] = Channel(
                        c["id"], c["topic"], c["encoding"], c.get("schemaName", ""),
                        c.get("schemaEncoding", ""), c.get("schema", ""),
                    )  # fmt: skip
            elif doc.get("op") == "unadvertise":
                for cid in doc["channelIds"]:
                    gone = self.channels.pop(cid, None)
                    self.log.append(f"unadvertised {cid} ({gone.topic if gone else '?'})")
            elif doc.get("op") == "status":
                message = str(doc.get("message"))
                self.log.append(f"status {doc.get('level')}: {message}")
                # foxglove-sdk 0.30 can advertise a channel before it takes subscriptions
                # to it (seen: "Unknown channel ID: 27" for /odom): forget that one, so
                # that the next subscribe() asks again, as a viewer that retries would
                if (found := re.fullmatch(r"Unknown channel ID: (\d+)", message)) is not None:
                    cid = int(found.group(1))
                    self.subscribed = {s: c for s, c in self.subscribed.items() if c != cid}
            return
        if frame and frame[0] == MESSAGE_DATA:
            sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
            cid = self.subscribed.get(sub_id)
            if cid is not None and cid in self.channels:
                topic = self.channels[cid].topic
                self.received.setdefault(topic, []).append((log_time, bytes(frame[13:])))
            elif len(self.log) < 50:
                self.log.append(f"data for subscription {sub_id} (channel {cid}): not ours")

    def pump(self, until: Callable[[], bool], timeout: float) -> bool:
        """Read frames until ``until()`` or ``timeout`` [s]; whether ``until()`` came true."""
        assert self.connection is not None
        deadline = time.monotonic() + timeout
        while not until():
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            try:
                frame = self.connection.recv(timeout=min(left, 0.5))
            except TimeoutError:
                continue
            self._handle(frame)
        return True

    def subscribe(self, channel_ids: list[int]) -> None:
        """Subscribe to these channels (those not yet subscribed)."""
        assert self.connection is not None
        new = [c for c in channel_ids if c not in self.subscribed.values()]
        subs = []
        for cid in new:
            sid = self._next_subscription
            self._next_subscription += 1
            self.subscribed[sid] = cid
            subs.append({"id": sid, "channelId": cid})
        if subs:
            self.connection.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def unsubscribe(self, channel_ids: list[int]) -> None:
        """End the subscriptions to these channels."""
        assert self.connection is not None
        ids = [s for s, c in self.subscribed.items() if c in channel_ids]
        for sid in ids:
            del self.subscribed[sid]
        if ids:
            self.connection.send(json.dumps({"op": "unsubscribe", "subscriptionIds": ids}))

    def channel(self, topic: str) -> Channel:
        return next(c for c in self.channels.values() if c.topic == topic)

    def close(self) -> None:
        self._stack.close()


def decode_cdr(channel: Channel, payload: bytes) -> Any:
    """A ``cdr`` payload decoded with the channel's own ``ros2msg`` schema (rosbags)."""
    assert channel.encoding == "cdr" and channel.schema_encoding == "ros2msg"
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(channel.schema, channel.schema_name))
    return store.deserialize_cdr(payload, channel.schema_name)


def decode_proto(channel: Channel, payload: bytes) -> dict[str, Any]:
    """A ``protobuf`` payload decoded with the channel's own FileDescriptorSet."""
    assert channel.encoding == "protobuf" and channel.schema_encoding == "protobuf"
    types = descriptors(base64.b64decode(channel.schema))
    return decode_protobuf(types, channel.schema_name, payload)
