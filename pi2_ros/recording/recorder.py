"""The learner's bag writer: every message of a run into a rosbag2 bag (MCAP, profile ``ros2``).

The bag is written by rosbags' rosbag2 ``Writer`` (pinned ``rosbags==0.11.9``) with the MCAP storage
plugin: ``<bag>/metadata.yaml`` + ``<bag>/<name>.mcap``, ``ros2msg`` schemas with RIHS01 hashes, ``cdr``
messages serialized by rclpy (``rclpy.serialization.serialize_message``, the bytes a publisher sends), and
each topic's offered QoS as ``ros2 bag record`` stores it. ``ros2 bag info/play`` and Foxglove open it.

Durability: rosbags' McapWriter keeps the current chunk in memory until it holds 1 MB, so a killed writer
would lose everything since the last full chunk. :meth:`BagRecorder.end_trial` therefore closes the chunk
and flushes the file after every trial (the learner calls it after each result and update): a SIGKILL then
loses at most the trial in flight, and ``pi2 bag recover`` rebuilds a valid bag from the complete chunks.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from rclpy.serialization import serialize_message

from pi2_ros.parameters import ParameterError
from pi2_ros.recording.types import msgdef, msgtype_of, qos_to_rosbags, topic_qos

__all__ = ["BagExistsError", "BagRecorder"]

#: Types whose definitions are loaded when the bag is created (others are loaded when first recorded).
PRELOAD = ("pi2_msgs/msg/RunInfo", "pi2_msgs/msg/RolloutRequest", "pi2_msgs/msg/RolloutResult",
           "pi2_msgs/msg/RolloutRequestBatch", "pi2_msgs/msg/RolloutResultBatch", "pi2_msgs/msg/PolicyUpdate")


class BagExistsError(ParameterError):
    """The bag folder exists already (a recorder never overwrites a bag)."""


class BagRecorder:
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
        self.path = Path(path)
        if self.path.exists():
            raise BagExistsError(f"bag folder {self.path} exists already; recording never overwrites a bag, "
                                 f"choose a new name")
        self.fsync = fsync
        self._writer = Writer(self.path, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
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
        if self._writer.storage is None:
            raise RuntimeError(f"bag {self.path} is closed")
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
        self.busy_seconds += time.perf_counter() - t0

    def end_trial(self) -> None:
        """Make everything recorded so far durable: close the MCAP chunk and flush the file."""
        t0 = time.perf_counter()
        storage = self._writer.storage
        if storage is None:
            return
        # rosbags 0.11.9 internals (pinned): McapWriter.chunk is the pending in-memory chunk, close_chunk()
        # writes it with its message indexes, bio is the open file. A chunk without messages is not closed
        # (its time range would be empty); its schema/channel records go out with the next one.
        if storage.chunk.msgs:
            storage.close_chunk()
        storage.bio.flush()
        if self.fsync:
            os.fsync(storage.bio.fileno())
        self.busy_seconds += time.perf_counter() - t0

    def close(self) -> None:
        """Finish the bag: summary, footer, metadata.yaml. Idempotent."""
        if self._writer.storage is None:
            return
        t0 = time.perf_counter()
        for key, value in self.custom_data.items():
            self._writer.set_custom_data(key, value)
        self._writer.set_custom_data("pi2.recording_seconds", f"{self.busy_seconds:.6f}")
        self._writer.set_custom_data("pi2.recording_setup_seconds", f"{self.setup_seconds:.6f}")
        self._writer.close()
        self.close_seconds = time.perf_counter() - t0

    def __enter__(self) -> BagRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
