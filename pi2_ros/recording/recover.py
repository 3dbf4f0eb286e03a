"""``pi2 bag recover PATH``: turn the bag of a killed recorder into a complete, valid bag.

A recorder killed with SIGKILL leaves ``<bag>/<name>.mcap`` without summary and footer and no
``metadata.yaml``; readers refuse it. Its complete records are still there: the recorder closed an MCAP
chunk and flushed the file after every trial (:meth:`~pi2_ros.recording.recorder.BagRecorder.end_trial`).
Recovery streams the file with the ``mcap`` library's ``StreamReader`` -- which yields every complete record
up to the break -- and writes the schemas, channels (with their QoS) and messages into a fresh bag with
rosbags' Writer, then puts it in place of the damaged one (kept as ``<name>.mcap.damaged`` unless
``--no-backup``). The incomplete chunk at the end -- the trial in flight -- is dropped.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pi2_ros.recording.reader import BagError, open_bag, resolve

__all__ = ["RecoveryReport", "recover"]

MAGIC = b"\x89MCAP0\r\n"
SEPARATOR = "=" * 80


@dataclass
class RecoveryReport:
    """What :func:`recover` did: messages kept per topic, whether the file ended in a damaged tail."""

    path: Path
    kept: dict[str, int] = field(default_factory=dict)
    truncated: bool = False
    reason: str = ""
    already_complete: bool = False
    backup: Path | None = None

    @property
    def total(self) -> int:
        return sum(self.kept.values())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", help="bag folder whose recorder was killed (or its .mcap file)")
    parser.add_argument("--no-backup", action="store_true",
                        help="delete the damaged file instead of keeping it as <name>.mcap.damaged")


def _hash(msgtype: str, text: str) -> str:
    """RIHS01 of ``msgtype``: from the project's typestore, else from the schema's own definitions."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from pi2_ros.recording.types import msgdef

    try:
        return msgdef(msgtype)[1]
    except Exception:
        pass
    store = get_typestore(Stores.EMPTY)
    parts = text.split(SEPARATOR + "\n")
    types = get_types_from_msg(parts[0], msgtype)
    for part in parts[1:]:
        head, _, body = part.partition("\n")
        name = head.removeprefix("MSG: ").strip()
        pkg, _, short = name.rpartition("/")
        types.update(get_types_from_msg(body, f"{pkg.split('/')[0]}/msg/{short}"))
    store.register(types)
    return store.hash_rihs01(msgtype)


def _qos(channel: Any) -> list[Any]:
    from rosbags.rosbag2.metadata import parse_qos

    text = channel.metadata.get("offered_qos_profiles", "")
    try:
        return parse_qos(text) if text else []
    except Exception:
        return []


def _mcap_file(folder: Path) -> Path:
    named = folder / f"{folder.name}.mcap"
    if named.exists():
        return named
    files = sorted(folder.glob("*.mcap"))
    if len(files) != 1:
        raise BagError(f"{folder}: expected one .mcap file to recover, found {len(files)}")
    return files[0]


def recover(path: Path | str, backup: bool = True) -> RecoveryReport:
    """Rebuild a complete bag in place from the readable part of its MCAP file.

    Raises:
        BagError: no MCAP file, not MCAP, or no complete record in it (the text names the file).
    """
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    from rosbags.rosbag2 import StoragePlugin, Writer

    folder = resolve(Path(path))
    report = RecoveryReport(folder)
    if (folder / "metadata.yaml").exists():
        try:
            open_bag(folder, require_run_info=False).close()
            report.already_complete = True
            with open_bag(folder, require_run_info=False) as bag:
                report.kept = {t.name: t.count for t in bag.topics.values()}
            return report
        except BagError:
            pass  # a metadata.yaml beside a damaged file: rebuild both
    source = _mcap_file(folder)
    size = source.stat().st_size
    with source.open("rb") as f:
        head = f.read(8)
    if size == 0:
        raise BagError(f"{source}: the file is empty (0 bytes): nothing to recover")
    if head != MAGIC:
        raise BagError(f"{source}: not an MCAP file (no MCAP magic at its start): cannot recover")

    tmp_root = Path(tempfile.mkdtemp(prefix=f".{folder.name}.recover-", dir=folder.parent))
    target = tmp_root / folder.name
    try:
        schemas: dict[int, Schema] = {}
        conns: dict[int, Any] = {}
        writer = Writer(target, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        try:
            with source.open("rb") as f:
                reader = StreamReader(f, record_size_limit=size)
                try:
                    for record in reader.records:
                        if isinstance(record, Schema):
                            schemas[record.id] = record
                        elif isinstance(record, Channel):
                            schema = schemas.get(record.schema_id)
                            if schema is None or record.id in conns:
                                continue
                            text = schema.data.decode()
                            conns[record.id] = writer.add_connection(
                                record.topic, schema.name, msgdef=text, rihs01=_hash(schema.name, text),
                                serialization_format=record.message_encoding,
                                offered_qos_profiles=_qos(record),
                            )
                        elif isinstance(record, Message) and record.channel_id in conns:
                            conn = conns[record.channel_id]
                            writer.write(conn, record.log_time, record.data)
                            report.kept[conn.topic] = report.kept.get(conn.topic, 0) + 1
                except Exception as exc:  # the break: a record cut off by the kill
                    report.truncated = True
                    report.reason = f"{type(exc).__name__}: {exc}".strip()
                else:
                    report.truncated = False
        finally:
            writer.close()
        if report.total == 0:
            raise BagError(f"{source}: no complete message in the file ({report.reason or 'empty'}): "
                           f"nothing to recover")
        open_bag(target, require_run_info=False).close()  # the rebuilt bag must read back
        damaged = source.with_name(source.name + ".damaged")
        if backup:
            source.replace(damaged)
            report.backup = damaged
        else:
            source.unlink()
        stale = folder / "metadata.yaml"
        if stale.exists():
            if backup:
                stale.replace(folder / "metadata.yaml.damaged")
            else:
                stale.unlink()
        shutil.move(str(target / f"{folder.name}.mcap"), str(folder / f"{folder.name}.mcap"))
        shutil.move(str(target / "metadata.yaml"), str(folder / "metadata.yaml"))
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    return report


def run(args: argparse.Namespace) -> int:
    try:
        report = recover(args.path, backup=not args.no_backup)
    except BagError as exc:
        print(f"pi2 bag recover: {exc}", file=sys.stderr)
        return 1
    counts = ", ".join(f"{t} {n}" for t, n in report.kept.items())
    if report.already_complete:
        print(f"pi2 bag recover: {report.path} is complete already ({report.total} messages: {counts}); "
              f"nothing to do")
        return 0
    tail = "dropped the incomplete tail (the trial in flight)" if report.truncated else "the file was whole"
    print(f"pi2 bag recover: {report.path}: kept {report.total} messages ({counts}); {tail}")
    if report.backup is not None:
        print(f"pi2 bag recover: the damaged file is kept as {report.backup}")
    return 0
