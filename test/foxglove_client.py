"""A minimal Foxglove WebSocket protocol client on the Python standard library (tests only).

The project venv has no WebSocket client package, so this speaks RFC 6455 itself: the HTTP upgrade
offering the ``foxglove.sdk.v1`` and ``foxglove.websocket.v1`` subprotocols (the same protocol under
two names; foxglove-sdk 0.30.3 accepts only the first, older servers only the second), masked client frames, unmasked
server frames (fragmented or not), ping/pong and close. On top of it the Foxglove protocol's server side as a
viewer sees it: ``serverInfo``, ``advertise`` / ``unadvertise`` (the channels), ``subscribe``, and
binary message data (opcode 1: subscription id u32, log time u64, payload, little-endian) and
``fetchAsset`` (answered with binary opcode 4).

Payloads are decoded with the schema the server advertised: ``json`` with ``json.loads``,
``protobuf`` by building the message class from the advertised FileDescriptorSet (google.protobuf,
which onnx brings into the venv), so a test checks what a real viewer would decode.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
import select
import socket
import struct
import time
from dataclasses import dataclass, field

SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
_GUID = "258EAFA5-E914-47DA-95CA-C5AB0DC85B11"  # RFC 6455 section 1.3
OP_CONT, OP_TEXT, OP_BINARY, OP_CLOSE, OP_PING, OP_PONG = 0x0, 0x1, 0x2, 0x8, 0x9, 0xA


@dataclass
class Received:
    topic: str
    log_time: int  # ns
    payload: bytes
    decoded: object = None


@dataclass
class FoxgloveClient:
    host: str
    port: int
    timeout: float = 10.0
    channels: dict[str, dict] = field(default_factory=dict)  # topic -> advertised channel
    server_info: dict | None = None
    messages: dict[str, list[Received]] = field(default_factory=dict)  # topic -> received, in order
    statuses: list[dict] = field(default_factory=list)
    assets: dict[int, tuple[int, str, bytes]] = field(default_factory=dict)  # request id -> (status, error, data)

    def __post_init__(self) -> None:
        self._sock = socket.create_connection((self.host, self.port), timeout=self.timeout)
        self._buf = b""
        self._subs: dict[int, str] = {}  # subscription id -> topic
        self._decoders: dict[int, object] = {}  # channel id -> decode(payload)
        self._handshake()

    # ------------------------------------------------------------------ RFC 6455
    def _handshake(self) -> None:
        key = base64.b64encode(os.urandom(16)).decode()
        request = (
            f"GET / HTTP/1.1\r\nHost: {self.host}:{self.port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
            f"Sec-WebSocket-Protocol: {', '.join(SUBPROTOCOLS)}\r\n\r\n"
        )
        self._sock.sendall(request.encode())
        while b"\r\n\r\n" not in self._buf:
            self._fill()
        head, self._buf = self._buf.split(b"\r\n\r\n", 1)
        lines = head.decode("latin-1").split("\r\n")
        if " 101 " not in lines[0] + " ":
            raise ConnectionError(f"upgrade refused: {lines[0]}")
        headers = {k.strip().lower(): v.strip() for k, _, v in (line.partition(":") for line in lines[1:])}
        accept = base64.b64encode(hashlib.sha1((key + _GUID).encode()).digest()).decode()
        if headers.get("sec-websocket-accept") != accept:
            raise ConnectionError("bad Sec-WebSocket-Accept")
        self.subprotocol = headers.get("sec-websocket-protocol")
        if self.subprotocol not in SUBPROTOCOLS:
            raise ConnectionError(f"server chose subprotocol {headers.get('sec-websocket-protocol')!r}")

    def _fill(self) -> None:
        data = self._sock.recv(65536)
        if not data:
            raise ConnectionError("server closed the connection")
        self._buf += data

    def _take(self, n: int) -> bytes:
        while len(self._buf) < n:
            self._fill()
        out, self._buf = self._buf[:n], self._buf[n:]
        return out

    def _read_frame(self) -> tuple[bool, int, bytes]:
        b0, b1 = self._take(2)
        fin, opcode, masked, n = bool(b0 & 0x80), b0 & 0x0F, bool(b1 & 0x80), b1 & 0x7F
        if n == 126:
            (n,) = struct.unpack(">H", self._take(2))
        elif n == 127:
            (n,) = struct.unpack(">Q", self._take(8))
        mask = self._take(4) if masked else b""
        payload = self._take(n)
        if masked:
            payload = bytes(c ^ mask[i % 4] for i, c in enumerate(payload))
        return fin, opcode, payload

    def _send_frame(self, opcode: int, payload: bytes) -> None:
        n = len(payload)
        head = bytes([0x80 | opcode])
        if n < 126:
            head += bytes([0x80 | n])
        elif n < 1 << 16:
            head += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            head += bytes([0x80 | 127]) + struct.pack(">Q", n)
        mask = os.urandom(4)
        self._sock.sendall(head + mask + bytes(c ^ mask[i % 4] for i, c in enumerate(payload)))

    def _read_message(self) -> tuple[int, bytes] | None:
        """One whole data message (fragments joined); control frames are answered on the way."""
        parts, first_op = [], None
        while True:
            fin, opcode, payload = self._read_frame()
            if opcode == OP_PING:
                self._send_frame(OP_PONG, payload)
                continue
            if opcode == OP_PONG:
                continue
            if opcode == OP_CLOSE:
                raise ConnectionError(f"server sent close {payload[:2].hex()} {payload[2:].decode(errors='replace')}")
            if opcode != OP_CONT:
                first_op = opcode
            parts.append(payload)
            if fin:
                return first_op, b"".join(parts)

    def close(self) -> None:
        try:
            self._send_frame(OP_CLOSE, struct.pack(">H", 1000))
        except OSError:
            pass
        self._sock.close()

    # ------------------------------------------------------------------ Foxglove protocol
    def poll(self, timeout: float) -> bool:
        """Handle the messages that arrive within ``timeout`` s; True if any did."""
        got = False
        deadline = time.monotonic() + timeout
        while True:
            if not self._buf:
                left = deadline - time.monotonic()
                if left <= 0 or not select.select([self._sock], [], [], left)[0]:
                    return got
            opcode, payload = self._read_message()
            got = True
            if opcode == OP_TEXT:
                self._on_text(json.loads(payload))
            elif opcode == OP_BINARY:
                self._on_binary(payload)

    def _on_text(self, msg: dict) -> None:
        op = msg.get("op")
        if op == "serverInfo":
            self.server_info = msg
        elif op == "advertise":
            for ch in msg["channels"]:
                self.channels[ch["topic"]] = ch
                self._decoders[ch["id"]] = make_decoder(ch)
        elif op == "unadvertise":
            gone = set(msg["channelIds"])
            self.channels = {t: c for t, c in self.channels.items() if c["id"] not in gone}
        elif op == "status":
            self.statuses.append(msg)

    def _on_binary(self, data: bytes) -> None:
        if data[0] == 0x04:  # fetchAsset response: request id u32, status u8 (0 ok), error length u32, error, data
            request_id, status, n = struct.unpack_from("<IBI", data, 1)
            error = data[10 : 10 + n].decode(errors="replace")
            self.assets[request_id] = (status, error, data[10 + n :])
            return
        if data[0] != 0x01:  # 0x02 = server time: not used here
            return
        sub_id, log_time = struct.unpack_from("<IQ", data, 1)
        topic = self._subs.get(sub_id)
        if topic is None:
            return
        payload = data[13:]
        channel_id = self.channels[topic]["id"]
        decoded = self._decoders[channel_id](payload)
        self.messages.setdefault(topic, []).append(Received(topic, log_time, payload, decoded))

    def wait_channels(self, topics, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not set(topics) <= set(self.channels):
            if time.monotonic() > deadline:
                raise TimeoutError(
                    f"channels {sorted(set(topics) - set(self.channels))} not advertised; "
                    f"advertised: {sorted(self.channels)}"
                )
            self.poll(0.1)

    def subscribe(self, *topics: str) -> None:
        subs = []
        for topic in topics:
            sub_id = len(self._subs) + 1
            self._subs[sub_id] = topic
            subs.append({"id": sub_id, "channelId": self.channels[topic]["id"]})
        self._send_frame(OP_TEXT, json.dumps({"op": "subscribe", "subscriptions": subs}).encode())

    def fetch_asset(self, uri: str, timeout: float) -> tuple[int, str, bytes]:
        """The server's answer to fetchAsset ``uri``: (status: 0 ok, 1 error; error text; data)."""
        request_id = len(self.assets) + 1000
        self._send_frame(OP_TEXT, json.dumps({"op": "fetchAsset", "uri": uri, "requestId": request_id}).encode())
        deadline = time.monotonic() + timeout
        while request_id not in self.assets:
            if time.monotonic() > deadline:
                raise TimeoutError(f"no answer to fetchAsset {uri}")
            self.poll(0.1)
        return self.assets[request_id]


def make_decoder(channel: dict):
    """payload bytes -> a Python value, from the channel's advertised encoding and schema."""
    encoding = channel["encoding"]
    if encoding == "json":
        return lambda payload: json.loads(payload)
    if encoding == "protobuf":
        from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

        fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
        pool = descriptor_pool.DescriptorPool()
        pending = list(fds.file)
        while pending:  # a file goes into the pool after the files it imports
            added = {f.name for f in fds.file} - {f.name for f in pending}
            ready = [f for f in pending if set(f.dependency) <= added]
            if not ready:
                raise ValueError(f"unresolved protobuf imports in the schema of {channel['topic']}")
            for f in ready:
                pool.Add(f)
                pending.remove(f)
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))
        return cls.FromString
    return lambda payload: payload
