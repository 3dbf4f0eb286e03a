"""``pi2 bag recover PATH [--out DIR]``: rebuild a complete, valid bag from the intact part of its MCAP file.

Two kinds of damage: a recorder killed with SIGKILL leaves ``<bag>/<name>.mcap`` without summary and footer
and no ``metadata.yaml`` (its complete chunks are there: the recorder closed a chunk and flushed the file
after every trial, :meth:`~pi2_ros.recording.recorder.BagRecorder.end_trial`); a damaged file (a bad disk
block, a bit flip) has chunks whose CRC or framing is wrong. Recovery walks the file record by record, each
parsed and CRC-checked by the ``mcap`` library's ``StreamReader``; a record that does not parse or check is
skipped, and the walk resumes at the next chunk that does. Every message of an intact chunk is kept, with
the schemas and channels (and their QoS) it needs, from the chunks or, when the file's summary is intact,
from the summary. What was lost is counted from the summary's statistics or metadata.yaml when one of them
can be trusted. The messages are written into a fresh bag with rosbags' Writer (with checksums), read back,
and put in place of the damaged file (kept as ``<name>.mcap.damaged`` unless ``--no-backup``), or into
``--out DIR`` (a full disk cannot rebuild a bag in place).
"""

from __future__ import annotations

import argparse
import io
import mmap
import shutil
import struct
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pi2_ros.recording.integrity import seal as seal_crcs
from pi2_ros.recording.integrity import verify as verify_crcs
from pi2_ros.recording.integrity import write_chunk_crcs
from pi2_ros.recording.reader import BagError, open_bag, read_metadata, resolve

__all__ = ["RecoveryReport", "recover"]

MAGIC = b"\x89MCAP0\r\n"
SEPARATOR = "=" * 80
_CHUNK = 0x06
_HEAD = struct.Struct("<BQ")  # a record's opcode and length
_END = _HEAD.pack(0x02, 20) + bytes(20) + MAGIC  # an empty footer and the closing magic


@dataclass
class RecoveryReport:
    """What :func:`recover` did: messages kept per topic, what was lost, where the rebuilt bag is."""

    path: Path
    kept: dict[str, int] = field(default_factory=dict)
    truncated: bool = False
    reason: str = ""
    already_complete: bool = False
    backup: Path | None = None
    out: Path | None = None
    damaged: int = 0  # damaged records skipped (chunks whose CRC or framing is wrong)
    lost: int | None = None  # messages lost, when the damaged file says how many it held

    @property
    def total(self) -> int:
        return sum(self.kept.values())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", help="bag folder whose recorder was killed or whose file is damaged")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="write the rebuilt bag to this new folder and leave the damaged one as it is")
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


def _parse(data: Any, at: int, end: int) -> list[Any] | None:
    """The records of the one record at ``data[at:end]`` (a chunk's inner records, CRC-checked), or None if
    it does not parse or check."""
    from mcap.records import Footer
    from mcap.stream_reader import StreamReader

    # the record, then a footer and the magic: the reader stops there, and running out of bytes anywhere
    # else means the record is cut or lies about its lengths
    reader = StreamReader(io.BytesIO(data[at:end] + _END), skip_magic=True, validate_crcs=True,
                          record_size_limit=end - at + len(_END))
    try:
        return [r for r in reader.records if not isinstance(r, Footer)]
    except Exception:  # mcap's parse and CRC errors
        return None


def _records(data: Any, report: RecoveryReport) -> Iterator[Any]:
    """Every intact record of the MCAP bytes ``data`` in file order (chunks broken up into their records).
    A record that does not parse or check is skipped: the walk goes on after it when its length is sane, at
    the next chunk that parses and checks otherwise. The file's end in the middle of a record ends it."""
    from mcap.records import DataEnd, Footer

    size = len(data)
    at = len(MAGIC)
    while at < size:
        if at + _HEAD.size > size:
            report.truncated, report.reason = True, f"the file ends inside a record header at byte {at}"
            return
        _, length = _HEAD.unpack_from(data, at)
        end = at + _HEAD.size + length
        parsed = _parse(data, at, end) if end <= size else None
        if parsed is None:
            nxt = _resync(data, at + 1)
            if nxt is None and end > size:
                report.truncated, report.reason = True, f"the file ends inside a record at byte {at}"
                return
            report.damaged += 1
            if nxt is None:
                report.reason = f"no intact record after byte {at}"
                return
            at = nxt
            continue
        for record in parsed:
            if isinstance(record, (DataEnd, Footer)):
                return
            yield record
        at = end


def _resync(data: Any, start: int) -> int | None:
    """Offset of the next chunk record at or after ``start`` that parses and passes its CRC."""
    at = start
    while True:
        at = data.find(bytes([_CHUNK]), at)
        if at < 0 or at + _HEAD.size > len(data):
            return None
        _, length = _HEAD.unpack_from(data, at)
        end = at + _HEAD.size + length
        if end <= len(data) and length >= 8 * 3 + 4 + 4 + 8 and _parse(data, at, end):
            return at
        at += 1


def _summary(source: Path) -> Any:
    """The file's summary if it is intact (footer and summary CRC check out), else None."""
    from mcap.reader import make_reader

    try:
        if not verify_crcs(source, data=False):
            return None
        with source.open("rb") as f:
            return make_reader(f).get_summary()
    except Exception:  # IntegrityError, OSError, or the summary's own parse errors
        return None


def _recorded_total(folder: Path, summary: Any) -> int | None:
    """How many messages the damaged bag held: its summary's statistics, else its metadata.yaml's count."""
    if summary is not None and summary.statistics is not None:
        return int(summary.statistics.message_count)
    try:
        count = read_metadata(folder / "metadata.yaml").get("message_count")
        return int(count) if isinstance(count, int) and count >= 0 else None
    except BagError:
        return None


def _rebuild(source: Path, target: Path, report: RecoveryReport) -> None:
    """Write every intact message of ``source`` into the new bag ``target``."""
    from mcap.records import Channel, Message, Schema
    from rosbags.rosbag2 import StoragePlugin, Writer

    summary = _summary(source)
    schemas: dict[int, Any] = dict(summary.schemas) if summary is not None else {}
    channels: dict[int, Any] = dict(summary.channels) if summary is not None else {}
    conns: dict[int, Any] = {}
    writer = Writer(target, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    write_chunk_crcs(writer.storage)
    try:
        with source.open("rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
            for record in _records(data, report):
                if isinstance(record, Schema):
                    schemas.setdefault(record.id, record)
                elif isinstance(record, Channel):
                    channels.setdefault(record.id, record)
                elif isinstance(record, Message):
                    conn = conns.get(record.channel_id)
                    if conn is None:
                        channel = channels.get(record.channel_id)
                        schema = schemas.get(channel.schema_id) if channel is not None else None
                        if schema is None:
                            continue  # its channel's definition was in a damaged chunk
                        text = schema.data.decode(errors="replace")
                        conn = conns[record.channel_id] = writer.add_connection(
                            channel.topic, schema.name, msgdef=text, rihs01=_hash(schema.name, text),
                            serialization_format=channel.message_encoding, offered_qos_profiles=_qos(channel),
                        )
                    writer.write(conn, record.log_time, record.data)
                    report.kept[conn.topic] = report.kept.get(conn.topic, 0) + 1
    finally:
        writer.close()
    seal_crcs(target / f"{target.name}.mcap")
    total = _recorded_total(source.parent, summary)
    if total is not None:
        report.lost = max(0, total - report.total)


def recover(path: Path | str, backup: bool = True, out: Path | str | None = None) -> RecoveryReport:
    """Rebuild a complete bag from the intact part of its MCAP file, in place or into ``out``.

    Raises:
        BagError: no MCAP file, not MCAP, no intact message in it, or the new bag cannot be written (the text
            names the file).
    """
    from pi2_ros.recording.recorder import RESERVE_NAME, BagPathError, check_bag_path

    folder = resolve(Path(path))
    report = RecoveryReport(folder)
    if (folder / "metadata.yaml").exists():
        try:
            with open_bag(folder, require_run_info=False) as bag:
                report.kept = {t.name: t.count for t in bag.topics.values()}
            report.already_complete = True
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
    if out is not None:
        try:
            target = check_bag_path(Path(out))
        except BagPathError as exc:
            raise BagError(f"pi2 bag recover --out: {exc}") from exc
        tmp_root = None
    else:
        (folder / RESERVE_NAME).unlink(missing_ok=True)  # a killed recorder's reserve: free space first
        try:
            tmp_root = Path(tempfile.mkdtemp(prefix=f".{folder.name}.recover-", dir=folder.parent))
        except OSError as exc:
            raise BagError(f"{folder.parent}: cannot write the recovered bag: {exc.strerror or exc}; "
                           f"`--out DIR` writes it on another disk") from exc
        target = tmp_root / folder.name
    try:
        try:
            _rebuild(source, target, report)
        except OSError as exc:
            shutil.rmtree(target, ignore_errors=True)
            raise BagError(f"{target}: cannot write the recovered bag: {exc.strerror or exc}"
                           f"{'' if out else '; `--out DIR` writes it on another disk'}") from exc
        if report.total == 0:
            shutil.rmtree(target, ignore_errors=True)
            raise BagError(f"{source}: no intact message in the file ({report.reason or 'empty'}): "
                           f"nothing to recover")
        open_bag(target, require_run_info=False).close()  # the rebuilt bag must read back
        if out is not None:
            report.out = target
            return report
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
        if tmp_root is not None:
            shutil.rmtree(tmp_root, ignore_errors=True)
    return report


def run(args: argparse.Namespace) -> int:
    try:
        report = recover(args.path, backup=not args.no_backup, out=args.out)
    except BagError as exc:
        print(f"pi2 bag recover: {exc}", file=sys.stderr)
        return 1
    counts = ", ".join(f"{t} {n}" for t, n in report.kept.items())
    if report.already_complete:
        print(f"pi2 bag recover: {report.path} is complete already ({report.total} messages: {counts}); "
              f"nothing to do")
        return 0
    parts = [f"kept {report.total} messages ({counts})"]
    if report.damaged:
        parts.append(f"skipped {report.damaged} damaged record{'s' if report.damaged > 1 else ''}")
    if report.lost is not None:
        parts.append(f"lost {report.lost} message{'s' if report.lost != 1 else ''}")
    if report.truncated:
        parts.append("dropped the incomplete tail (the trial in flight)")
    elif not report.damaged:
        parts.append("the file was whole")
    where = f" into {report.out}" if report.out is not None else ""
    print(f"pi2 bag recover: {report.path}{where}: {'; '.join(parts)}")
    if report.backup is not None:
        print(f"pi2 bag recover: the damaged file is kept as {report.backup}")
    return 0
