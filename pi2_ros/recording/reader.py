"""Open a recorded bag, check it is one this build can read, and iterate its messages.

:func:`open_bag` accepts the bag folder (or the ``.mcap`` inside it) and raises :class:`BagError` -- text
naming the file and what is wrong, never a traceback from a parser -- when the bag is missing, unfinished
(its writer was killed: no ``metadata.yaml``; ``pi2 bag recover`` repairs it), truncated or damaged, not
MCAP, empty, not a pi2 training bag (no ``/pi2/run_info``) or of another contract version. Reading uses
rosbags' rosbag2 reader; messages are deserialized by rclpy (``deserialize_message``) into pi2_msgs objects.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pi2_ros.recording.types import message_class

__all__ = ["Bag", "BagError", "BagMessage", "open_bag"]

RUN_INFO_TOPIC = "/pi2/run_info"


class BagError(ValueError):
    """A bag that cannot be read as a pi2 training bag; the text names the file and the problem."""


@dataclass(frozen=True)
class TopicSummary:
    """One recorded topic: message type, count and the QoS profiles it was offered with (rosbags Qos)."""

    name: str
    msgtype: str
    count: int
    qos: list[Any] = field(default_factory=list)


@dataclass
class BagMessage:
    """One recorded message: topic, type, receive time [ns], CDR bytes; ``message`` deserializes it."""

    topic: str
    msgtype: str
    timestamp: int
    data: bytes

    @property
    def message(self) -> Any:
        from rclpy.serialization import deserialize_message

        return deserialize_message(self.data, message_class(self.msgtype))


def _mcap_files(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.mcap"))


def _check_mcap_file(path: Path, bag: Path) -> None:
    """Magic at both ends: an MCAP file that was closed properly."""
    try:
        size = path.stat().st_size
        with path.open("rb") as f:
            head = f.read(8)
            f.seek(max(0, size - 8))
            tail = f.read(8)
    except OSError as exc:
        raise BagError(f"{path}: cannot be read: {exc}") from exc
    magic = b"\x89MCAP0\r\n"
    if size == 0:
        raise BagError(f"{path}: the file is empty (0 bytes)")
    if head != magic:
        raise BagError(f"{path}: not an MCAP file (it does not start with the MCAP magic bytes)")
    if tail != magic or size < 16:
        raise BagError(f"{path}: truncated (no MCAP footer: its writer was killed or the copy is incomplete);"
                       f" `pi2 bag recover {bag}` keeps every complete trial")


def resolve(path: Path) -> Path:
    """The bag folder ``path`` names (the folder itself, or the folder of a ``.mcap`` in it)."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag (neither a folder nor a file)")
    if path.is_file():
        if path.suffix == ".mcap" and (path.parent / "metadata.yaml").exists():
            return path.parent
        if path.suffix == ".mcap":
            return path.parent
        raise BagError(f"{path}: not a bag; give the bag folder (with metadata.yaml and a .mcap file)")
    return path


class Bag:
    """An open, validated bag (use :func:`open_bag`). Close it, or use it as a context manager."""

    def __init__(self, path: Path, reader: Any) -> None:
        self.path = path
        self._reader = reader
        meta = reader.storage.metadata  # rosbags DirectoryReader metadata (start, end, count, custom)
        self.start_ns: int = int(meta.start_time) if meta.message_count else 0
        self.end_ns: int = int(meta.end_time) if meta.message_count else 0
        self.message_count: int = int(meta.message_count)
        self.custom_data: dict[str, str] = dict(meta.custom or {})
        self.topics: dict[str, TopicSummary] = {}
        for c in reader.connections:
            prev = self.topics.get(c.topic)
            qos = list(getattr(c.ext, "offered_qos_profiles", []) or [])
            self.topics[c.topic] = TopicSummary(c.topic, c.msgtype, c.msgcount + (prev.count if prev else 0),
                                                qos or (prev.qos if prev else []))
        self.run_info: Any = None

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.start_ns) / 1e9

    def raw(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """The messages in recorded order (of ``topics`` only, if given), undeserialized."""
        wanted = None if topics is None else set(topics)
        conns = [c for c in self._reader.connections if wanted is None or c.topic in wanted]
        if not conns:
            return
        try:
            for conn, stamp, data in self._reader.messages(connections=conns):
                yield BagMessage(conn.topic, conn.msgtype, int(stamp), bytes(data))
        except BagError:
            raise
        except Exception as exc:  # a damaged chunk met while reading
            raise BagError(f"{self.path}: damaged data while reading messages: {exc}") from exc

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """(topic, timestamp [ns], deserialized message) in recorded order."""
        for m in self.raw(topics):
            yield m.topic, m.timestamp, m.message

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    def __enter__(self) -> Bag:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_bag(path: Path | str, require_run_info: bool = True) -> Bag:
    """Open and validate the bag at ``path``.

    Args:
        path: the bag folder (or its .mcap file).
        require_run_info: check it is a pi2 training bag of this build's contract version.

    Raises:
        BagError: naming the file and what is wrong with it.
    """
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    folder = resolve(Path(path))
    metadata = folder / "metadata.yaml"
    files = _mcap_files(folder)
    if not metadata.exists():
        if files:
            raise BagError(
                f"{folder}: unfinished bag: no metadata.yaml (its writer was killed before closing it); "
                f"`pi2 bag recover {folder}` rebuilds a complete bag from {files[0].name}"
            )
        if any(folder.glob("*.db3")):
            raise BagError(f"{folder}: a SQLite3 (.db3) bag; pi2 reads MCAP bags only "
                           f"(`ros2 bag convert` turns it into MCAP)")
        raise BagError(f"{folder}: not a rosbag2 bag (no metadata.yaml, no .mcap file)")
    try:
        import yaml

        doc = yaml.safe_load(metadata.read_text()) or {}
        info = doc["rosbag2_bagfile_information"]
        storage = info.get("storage_identifier")
        listed = [folder / p for p in info.get("relative_file_paths", [])]
    except (OSError, KeyError, TypeError, AttributeError, yaml.YAMLError) as exc:
        raise BagError(f"{metadata}: not a rosbag2 metadata file ({type(exc).__name__}: {exc})") from exc
    if storage != "mcap":
        raise BagError(f"{metadata}: storage {storage!r}; pi2 reads MCAP bags only "
                       f"(`ros2 bag convert` turns other storage into MCAP)")
    for file in listed:
        if not file.exists():
            raise BagError(f"{file}: listed in {metadata} but missing")
        _check_mcap_file(file, folder)
    try:
        reader = Reader(folder)
        reader.open()
    except (ReaderError, FileNotFoundError, OSError, ValueError, KeyError, EOFError) as exc:
        raise BagError(f"{folder}: cannot be read: {exc}") from exc
    except Exception as exc:  # mcap parsing errors of a damaged file
        raise BagError(f"{folder}: damaged MCAP data: {type(exc).__name__}: {exc}") from exc
    bag = Bag(folder, reader)
    try:
        if bag.message_count == 0:
            raise BagError(f"{folder}: the bag is empty (no messages recorded)")
        for t in bag.topics.values():
            try:
                message_class(t.msgtype)
            except ValueError as exc:
                raise BagError(f"{folder}: topic {t.name}: {exc}") from exc
        if require_run_info:
            check_run_info(bag)
    except BaseException:
        bag.close()
        raise
    return bag


def check_run_info(bag: Bag) -> Any:
    """Read the bag's RunInfo (first message on /pi2/run_info) and check its contract version."""
    from pi2_ros.contract import CONTRACT_VERSION

    if RUN_INFO_TOPIC not in bag.topics:
        raise BagError(f"{bag.path}: no {RUN_INFO_TOPIC} message: not a pi2 training bag")
    topic = bag.topics[RUN_INFO_TOPIC]
    if topic.msgtype != "pi2_msgs/msg/RunInfo":
        raise BagError(f"{bag.path}: {RUN_INFO_TOPIC} holds {topic.msgtype}, expected pi2_msgs/msg/RunInfo")
    for m in bag.raw([RUN_INFO_TOPIC]):
        try:
            info = m.message
        except Exception as exc:
            raise BagError(f"{bag.path}: {RUN_INFO_TOPIC} message cannot be deserialized: {exc}") from exc
        break
    else:
        raise BagError(f"{bag.path}: no {RUN_INFO_TOPIC} message: not a pi2 training bag")
    if int(info.contract_version) != CONTRACT_VERSION:
        raise BagError(
            f"{bag.path}: recorded with contract version {info.contract_version}; this build reads "
            f"contract version {CONTRACT_VERSION} bags only"
        )
    bag.run_info = info
    return info
