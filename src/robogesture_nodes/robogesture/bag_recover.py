"""A rosbag2 whose recorder never closed it (SIGKILL, a crash, power loss), made whole again.

Such a bag directory holds an MCAP file without its summary and footer (the last record may be cut
short) and no metadata.yaml. :func:`read_unclosed` reads the file front to back with the ``mcap``
library's stream reader and keeps every record that is complete; :func:`recover` writes those
messages, with their channels' message definitions and QoS, into a new bag closed the normal way
(MCAP summary, metadata.yaml), which every rosbag2 and MCAP reader opens.
``robogesture bag recover DIR [--out OUT]`` is the command.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

SEPARATOR = "=" * 80 + "\n"


@dataclass
class Unclosed:
    """What an unclosed MCAP file holds: schemas and channels by id, messages in file order."""

    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    messages: list = field(default_factory=list)  # mcap.records.Message
    complete: bool = False  # the file ended with its footer (it was closed after all)
    stopped_by: str = ""  # why reading stopped before the end, if it did


def read_unclosed(path: str | Path) -> Unclosed:
    """Every complete schema, channel and message record of the MCAP file at ``path``."""
    from mcap.records import Channel, Footer, Message, Schema
    from mcap.stream_reader import StreamReader

    out = Unclosed()
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, Schema):
                    out.schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    out.channels[rec.id] = rec
                elif isinstance(rec, Message):
                    out.messages.append(rec)
                elif isinstance(rec, Footer):
                    out.complete = True
        except Exception as exc:  # noqa: BLE001 - a cut-short record (EndOfFile, a truncated chunk): stop there
            out.stopped_by = f"{type(exc).__name__}: {exc}"
    return out


def _typestore_for(schemas) -> object:
    """A rosbags type store holding every message definition in ``schemas`` (ros2msg: the type
    itself, then its dependencies, each after a line of '=' and ``MSG: pkg/msg/Name``)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    for s in schemas:
        if s.encoding != "ros2msg":
            continue
        sections = s.data.decode().split(SEPARATOR)
        types = get_types_from_msg(sections[0], s.name)
        for sec in sections[1:]:
            head, _, body = sec.partition("\n")
            if head.startswith("MSG: "):
                types.update(get_types_from_msg(body, head[5:].strip()))
        store.register({k: v for k, v in types.items() if k not in store.fielddefs})
    return store


def find_mcap(bag_dir: Path) -> Path:
    files = sorted(bag_dir.glob("*.mcap"))
    if not files:
        raise FileNotFoundError(f"no .mcap file in {bag_dir}")
    if len(files) > 1:
        raise ValueError(f"{bag_dir} holds {len(files)} .mcap files; recover one bag at a time")
    return files[0]


def recover(bag_dir: str | Path, out_dir: str | Path) -> dict:
    """Write the complete messages of the unclosed bag ``bag_dir`` into a new bag ``out_dir``."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.metadata import parse_qos

    bag_dir, out_dir = Path(bag_dir), Path(out_dir)
    src = find_mcap(bag_dir)
    got = read_unclosed(src)
    store = _typestore_for(got.schemas.values())
    counts: dict[str, int] = {}
    with Writer(out_dir, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for cid, ch in got.channels.items():
            schema = got.schemas.get(ch.schema_id)
            if schema is None:
                continue
            qos = parse_qos(ch.metadata["offered_qos_profiles"]) if ch.metadata.get("offered_qos_profiles") else []
            conns[cid] = w.add_connection(
                ch.topic,
                schema.name,
                typestore=store,
                serialization_format=ch.message_encoding,
                offered_qos_profiles=qos,
            )
            counts[ch.topic] = 0
        for m in got.messages:
            if m.channel_id in conns:
                w.write(conns[m.channel_id], m.log_time, m.data)
                counts[got.channels[m.channel_id].topic] += 1
    return {
        "source": str(src),
        "out": str(out_dir),
        "messages": counts,
        "was_closed": got.complete,
        "stopped_by": got.stopped_by,
    }
