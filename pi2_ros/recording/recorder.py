"""The learner's bag writer: every message of a run into a rosbag2 bag (MCAP, profile ``ros2``).

The bag is written by rosbags' rosbag2 ``Writer`` (pinned ``rosbags==0.11.9``) with the MCAP storage
plugin: ``<bag>/metadata.yaml`` + ``<bag>/<name>.mcap``, ``ros2msg`` schemas with RIHS01 hashes, ``cdr``
messages serialized by rclpy (``rclpy.serialization.serialize_message``, the bytes a publisher sends), and
each topic's offered QoS as ``ros2 bag record`` stores it. ``ros2 bag info/play`` and Foxglove open it.

Durability: rosbags' McapWriter keeps the current chunk in memory until it holds 1 MB, so a killed writer
would lose everything since the last full chunk. :meth:`BagRecorder.end_trial` therefore closes the chunk
and flushes the file after every trial (the learner calls it after each result and update): a SIGKILL then
loses at most the trial in flight, and ``pi2 bag recover`` rebuilds a valid bag from the complete chunks.

Checksums: rosbags writes none, so every chunk's CRC is filled in as it is written and the data section's
and summary's when the bag is closed (:mod:`pi2_ros.recording.integrity`); readers verify them.

A full disk (any failed write): the recorder keeps a reserve file in the bag folder, big enough for the
bag's summary and metadata.yaml, and grows it before it is needed. When a write fails it cuts the file back
to the end of the last complete trial, frees the reserve, closes the bag there (valid, readable by every
reader) and raises :class:`RecordingStopped`, which ends the run with that one line.
"""

from __future__ import annotations

import errno
import os
import time
from collections import defaultdict
from contextlib import AbstractContextManager
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import Any

from rclpy.serialization import serialize_message

from pi2_ros.parameters import ParameterError
from pi2_ros.recording.integrity import seal, write_chunk_crcs
from pi2_ros.recording.types import msgdef, msgtype_of, qos_to_rosbags, topic_qos

__all__ = ["BagExistsError", "BagPathError", "BagRecorder", "RecordingStopped", "check_bag_path"]

#: Types whose definitions are loaded when the bag is created (others are loaded when first recorded).
PRELOAD = ("pi2_msgs/msg/RunInfo", "pi2_msgs/msg/RolloutRequest", "pi2_msgs/msg/RolloutResult",
           "pi2_msgs/msg/RolloutRequestBatch", "pi2_msgs/msg/RolloutResultBatch", "pi2_msgs/msg/PolicyUpdate")


#: The reserve kept free for closing the bag: summary and metadata.yaml (schemas, channels, statistics about
#: 40 KB), plus the chunk index that grows by one record (about 100 bytes) per chunk.
RESERVE_BASE = 256 * 1024
RESERVE_PER_CHUNK = 256
RESERVE_STEP = 64 * 1024
RESERVE_NAME = ".pi2-reserve"


class BagExistsError(ParameterError):
    """The bag folder exists already (a recorder never overwrites a bag)."""


class BagPathError(ParameterError):
    """A bag cannot be created at the path given (not writable, not a directory, ...)."""


class RecordingStopped(RuntimeError):
    """Writing the bag failed (a full disk, an I/O error); the bag was closed at the last complete trial."""


def check_bag_path(path: Path) -> Path:
    """Check that a new bag can be created at ``path`` before anything starts: the folder does not exist, and
    its parent exists (it is created) and takes a file. Returns ``path``.

    Raises:
        BagExistsError: ``path`` exists.
        BagPathError: the parent cannot be created or written, naming it and why.
    """
    path = Path(path)
    if path.exists():
        raise BagExistsError(f"bag folder {path} exists already; recording never overwrites a bag, "
                             f"choose a new name")
    parent = path.absolute().parent
    if parent.exists() and not parent.is_dir():
        raise BagPathError(f"cannot record a bag at {path}: {parent} is not a directory")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        with open(parent / f".{path.name}.pi2-write-test-{os.getpid()}", "xb") as f:
            f.write(b"\0")
        os.unlink(f.name)
    except OSError as exc:
        raise BagPathError(f"cannot record a bag at {path}: {exc.strerror or exc} "
                           f"({exc.filename or parent})") from exc
    return path


@dataclass
class _Durable:
    """Where the bag ended at the last complete trial: the file's length and the writer's bookkeeping then
    (rosbags 0.11.9 internals: Writer.connections/counts/timestamps, McapWriter lists and statistics)."""

    offset: int
    connections: int
    counts: dict[int, int]
    min_timestamp: int
    max_timestamp: int
    added_types: set[str]
    schemas: int
    channels: int
    chunks: int
    channel_stats: dict[int, int]
    message_start_time: int
    message_end_time: int


class BagRecorder(AbstractContextManager):
    """Records pi2 messages to a new rosbag2 MCAP bag.

    Args:
        path: the bag folder to create (its parent may not exist yet; the folder itself must not).
        fsync: also ``os.fsync`` at every :meth:`end_trial` (survives a power cut, not only a killed
            process; costs a disk round trip per trial).

    Raises:
        BagExistsError: ``path`` exists.
    """

    def __init__(self, path: Path, fsync: bool = False) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        t0 = time.perf_counter()
        self.path = check_bag_path(path)
        self.fsync = fsync
        self._writer = Writer(self.path, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP)
        self._reserve_path = self.path / RESERVE_NAME
        self._reserved = 0
        try:
            self._writer.open()
            write_chunk_crcs(self._writer.storage)
            self._writer.storage.bio.flush()  # the header is on disk: the first durable point
            self._reserve(RESERVE_BASE)
        except OSError as exc:  # a disk that is full already: no bag (what was created is removed), one line
            for made in (self.mcap_path, self._reserve_path):
                made.unlink(missing_ok=True)
            try:
                self.path.rmdir()
            except OSError:
                pass
            raise BagPathError(f"cannot record a bag at {self.path}: {exc.strerror or exc}") from exc
        self.stopped: str = ""  # why recording stopped (a failed write), or ""
        self._durable = self._snapshot()
        self._connections: dict[str, Any] = {}
        self._last_ns = 0
        self.custom_data: dict[str, str] = {}
        self.counts: dict[str, int] = {}
        for name in PRELOAD:  # message definitions and hashes now, not at the first message of a trial
            msgdef(name)
        #: seconds spent creating the bag and loading the message definitions (before any message).
        self.setup_seconds = time.perf_counter() - t0
        #: seconds spent inside record / end_trial (serializing, writing, closing chunks, flushing).
        self.busy_seconds = 0.0
        #: seconds spent in :meth:`close` (summary, footer, metadata.yaml), after the run.
        self.close_seconds = 0.0

    @property
    def mcap_path(self) -> Path:
        """The MCAP file being written."""
        return self.path / f"{self.path.name}.mcap"

    def _reserve(self, size: int) -> None:
        """Grow the reserve file to ``size`` bytes of allocated space (OSError when the disk is full)."""
        if size <= self._reserved:
            return
        fd = os.open(self._reserve_path, os.O_WRONLY | os.O_CREAT, 0o644)
        try:
            try:
                os.posix_fallocate(fd, 0, size)
            except OSError as exc:  # a file system without fallocate: write the bytes
                if exc.errno not in (errno.EOPNOTSUPP, errno.EINVAL):
                    raise
                os.pwrite(fd, bytes(size - self._reserved), self._reserved)
        finally:
            os.close(fd)
        self._reserved = size

    def _release_reserve(self) -> None:
        if self._reserve_path.exists():
            self._reserve_path.unlink()
        self._reserved = 0

    def _snapshot(self) -> _Durable:
        w, s = self._writer, self._writer.storage
        return _Durable(
            s.bio.tell(), len(w.connections), dict(w.counts), w.min_timestamp, w.max_timestamp,
            set(w.added_types), len(s.schemas), len(s.channels), len(s.chunks), dict(s.channel_stats),
            s.message_start_time, s.message_end_time,
        )

    def _stop(self, exc: OSError) -> None:
        """A write failed: close the bag at the last complete trial, then raise RecordingStopped."""
        d, w, s = self._durable, self._writer, self._writer.storage
        if s is None:  # the MCAP file was closed; metadata.yaml was not written
            self.stopped = (f"writing {self.path / 'metadata.yaml'} failed ({exc.strerror or exc}); the MCAP "
                            f"file is complete: `pi2 bag recover {self.path} --out DIR` rebuilds the bag")
            raise RecordingStopped(self.stopped) from exc
        try:
            s.bio.close()  # its buffer holds bytes past the last complete trial; they are cut off below
        except OSError:
            pass
        os.truncate(s.path, d.offset)
        self._release_reserve()
        s.bio = s.path.open("r+b")
        s.bio.seek(d.offset)
        del w.connections[d.connections:]
        w.counts, w.min_timestamp, w.max_timestamp, w.added_types = dict(d.counts), d.min_timestamp, \
            d.max_timestamp, set(d.added_types)
        del s.schemas[d.schemas:], s.channels[d.channels:], s.chunks[d.chunks:]
        s.chunk = type(s.chunk)(2**63 - 1, 0, BytesIO(), defaultdict(list))
        s.channel_stats, s.message_start_time, s.message_end_time = dict(d.channel_stats), \
            d.message_start_time, d.message_end_time
        self._connections = {t: c for t, c in self._connections.items() if c[0] in w.connections}
        self.counts = {c.topic: n for c in w.connections if (n := w.counts[c.id])}
        kept = sum(d.counts.values())
        try:
            self._close()
            where = f"closed at the last complete trial ({kept} messages)"
        except OSError as again:
            try:
                s.bio.close()
            except OSError:
                pass
            os.truncate(s.path, d.offset)
            where = (f"could not be closed ({again.strerror or again}); its {kept} messages up to the last "
                     f"complete trial are in {s.path}: `pi2 bag recover {self.path} --out DIR` rebuilds it "
                     f"on another disk")
        self.stopped = (f"writing bag {self.path} failed ({exc.strerror or exc}): recording stopped; the "
                        f"bag was {where}")
        raise RecordingStopped(self.stopped) from exc

    def _connection(self, topic: str, message: Any) -> Any:
        msgtype = msgtype_of(message)
        text, rihs01 = msgdef(msgtype)
        profile = topic_qos(topic)
        conn = self._writer.add_connection(
            topic, msgtype, msgdef=text, rihs01=rihs01, serialization_format="cdr",
            offered_qos_profiles=[qos_to_rosbags(profile)] if profile is not None else [],
        )
        return conn

    def record(self, topic: str, message: Any, data: bytes | None = None) -> None:
        """Append ``message`` (any rclpy message object) on ``topic``, stamped with the current time.

        ``data``: the message's CDR bytes when the caller has them already (what it published or received),
        so that nothing is serialized twice.
        """
        t0 = time.perf_counter()
        if self.stopped:
            raise RecordingStopped(self.stopped)
        if self._writer.storage is None:
            raise RuntimeError(f"bag {self.path} is closed")
        try:
            self._record(topic, message, data)
        except OSError as exc:
            self._stop(exc)
        self.busy_seconds += time.perf_counter() - t0

    def _record(self, topic: str, message: Any, data: bytes | None) -> None:
        found = self._connections.get(topic)
        if found is None:
            found = self._connections[topic] = (self._connection(topic, message), type(message))
        conn, cls = found
        if type(message) is not cls:
            raise TypeError(f"topic {topic} is recorded as {conn.msgtype}, got a {msgtype_of(message)}")
        stamp = max(time.time_ns(), self._last_ns + 1)  # strictly increasing: readers sort by time
        self._last_ns = stamp
        self._writer.write(conn, stamp, serialize_message(message) if data is None else data)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def end_trial(self) -> None:
        """Make everything recorded so far durable: close the MCAP chunk and flush the file."""
        t0 = time.perf_counter()
        if self.stopped:
            raise RecordingStopped(self.stopped)
        storage = self._writer.storage
        if storage is None:
            return
        # rosbags 0.11.9 internals (pinned): McapWriter.chunk is the pending in-memory chunk, close_chunk()
        # writes it with its message indexes, bio is the open file. A chunk without messages is not closed
        # (its time range would be empty); its schema/channel records go out with the next one.
        try:
            if storage.chunk.msgs:
                storage.close_chunk()
            storage.bio.flush()
            if self.fsync:
                os.fsync(storage.bio.fileno())
        except OSError as exc:
            self._stop(exc)
        self._durable = self._snapshot()
        need = RESERVE_BASE + RESERVE_PER_CHUNK * len(storage.chunks)
        if need > self._reserved:
            try:  # the trial just written is kept if the reserve cannot grow
                self._reserve(need + RESERVE_STEP)
            except OSError as exc:
                self._stop(exc)
        self.busy_seconds += time.perf_counter() - t0

    def close(self) -> None:
        """Finish the bag: summary, footer, metadata.yaml, checksums. Idempotent.

        Raises:
            RecordingStopped: the disk is full (the bag is closed at the last complete trial if it can be).
        """
        if self.stopped or self._writer.storage is None:
            return
        try:
            self._close()
        except OSError as exc:
            self._stop(exc)

    def _close(self) -> None:
        t0 = time.perf_counter()
        for key, value in self.custom_data.items():
            self._writer.set_custom_data(key, value)
        self._writer.set_custom_data("pi2.recording_seconds", f"{self.busy_seconds:.6f}")
        self._writer.set_custom_data("pi2.recording_setup_seconds", f"{self.setup_seconds:.6f}")
        self._release_reserve()
        self._writer.close()
        seal(self.mcap_path)
        self.close_seconds = time.perf_counter() - t0

    def __exit__(self, *exc: object) -> None:
        self.close()
