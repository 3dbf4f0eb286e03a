"""Open a recorded bag, check it is one this build can read, and iterate its messages.

:func:`open_bag` accepts the bag folder (or the ``.mcap`` inside it) and raises :class:`BagError` -- text
naming the file and what is wrong, never a traceback from a parser -- when the bag is missing, unfinished
(its writer was killed: no ``metadata.yaml``; ``pi2 bag recover`` repairs it), truncated or damaged, not
MCAP, empty, not a pi2 training bag (no ``/pi2/run_info``) or of another contract version. Nothing read
from a bag is trusted: ``metadata.yaml`` must be UTF-8 rosbag2 metadata whose files are plain names inside
the folder and whose topics and counts agree with the MCAP file's summary; the MCAP file's checksums are
verified (:mod:`pi2_ros.recording.integrity`: data section and summary when the bag is opened; rosbags'
reader checks each chunk's as it reads it). The bag is read with rosbags' rosbag2 reader, its summary
checked with the ``mcap`` reader's, and messages are deserialized by rclpy (``deserialize_message``) into
pi2_msgs objects.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pi2_ros.recording.integrity import IntegrityError, verify
from pi2_ros.recording.types import message_class

__all__ = ["Bag", "BagError", "BagMessage", "open_bag"]

RUN_INFO_TOPIC = "/pi2/run_info"


#: What a task name in a bag may look like (it names a registered task, never a file).
TASK_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_.-]{0,63}")


class BagError(ValueError):
    """A bag that cannot be read as a pi2 training bag; the text (one line) names the file and the problem."""

    def __init__(self, text: str) -> None:
        super().__init__(" ".join(str(text).split()))


@dataclass(frozen=True)
class TopicSummary:
    """One recorded topic: message type, count and the QoS profiles it was offered with (rosbags Qos)."""

    name: str
    msgtype: str
    count: int
    qos: list[Any] = field(default_factory=list)


@dataclass
class BagMessage:
    """One recorded message: topic, type, receive time [ns], CDR bytes, the file it is in; ``message``
    deserializes it (BagError if it cannot be)."""

    topic: str
    msgtype: str
    timestamp: int
    data: bytes
    source: Path = field(default_factory=Path)

    @property
    def message(self) -> Any:
        from rclpy.serialization import deserialize_message

        try:
            return deserialize_message(self.data, message_class(self.msgtype))
        except Exception as exc:  # rclpy raises several kinds on bytes that are not the type
            raise BagError(f"{self.source}: the {self.msgtype} message on {self.topic} at {self.timestamp} "
                           f"ns cannot be deserialized: {type(exc).__name__}: {exc}") from exc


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


class Bag(AbstractContextManager):
    """An open, validated bag (use :func:`open_bag`). Close it, or use it as a context manager."""

    def __init__(self, path: Path, reader: Any, files: list[Path]) -> None:
        self.path = path
        self._reader = reader
        self.files = files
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
        source = self.files[0] if len(self.files) == 1 else self.path
        try:  # rosbags checks each chunk's CRC as it reads the chunk
            for conn, stamp, data in self._reader.messages(connections=conns):
                yield BagMessage(conn.topic, conn.msgtype, int(stamp), bytes(data), source)
        except Exception as exc:  # a damaged chunk met while reading (CRC, framing, lengths)
            raise BagError(f"{source}: damaged data while reading messages: {type(exc).__name__}: {exc}"
                           ) from exc

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """(topic, timestamp [ns], deserialized message) in recorded order."""
        for m in self.raw(topics):
            yield m.topic, m.timestamp, m.message

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()
            self._reader = None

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
    info = read_metadata(metadata)
    storage = info.get("storage_identifier")
    if storage != "mcap":
        raise BagError(f"{metadata}: storage {storage!r}; pi2 reads MCAP bags only "
                       f"(`ros2 bag convert` turns other storage into MCAP)")
    listed = [folder / name for name in info.get("relative_file_paths", [])]
    if not listed:
        raise BagError(f"{metadata}: lists no MCAP file")
    for file in listed:
        if not file.exists():
            raise BagError(f"{file}: listed in {metadata} but missing")
        _check_mcap_file(file, folder)
        try:
            verify(file)
        except IntegrityError as exc:
            raise BagError(f"{file}: {exc}; `pi2 bag recover {folder} --out DIR` keeps every intact chunk"
                           ) from exc
        except OSError as exc:
            raise BagError(f"{file}: cannot be read: {exc.strerror or exc}") from exc
    try:
        reader = Reader(folder)
        reader.open()
    except (ReaderError, FileNotFoundError, OSError, ValueError, KeyError, EOFError) as exc:
        raise BagError(f"{folder}: cannot be read: {exc}") from exc
    except Exception as exc:  # mcap parsing errors of a damaged file
        raise BagError(f"{folder}: damaged MCAP data: {type(exc).__name__}: {exc}") from exc
    bag = Bag(folder, reader, listed)
    try:
        if bag.message_count == 0:
            raise BagError(f"{folder}: the bag is empty (no messages recorded)")
        for t in bag.topics.values():
            try:
                message_class(t.msgtype)
            except ValueError as exc:
                raise BagError(f"{folder}: topic {t.name}: {exc}") from exc
        _check_summary(bag, metadata)
        if require_run_info:
            check_run_info(bag)
    except BaseException:
        bag.close()
        raise
    return bag


def read_metadata(metadata: Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` of ``metadata`` (a metadata.yaml), checked: UTF-8 YAML, a mapping,
    and ``relative_file_paths`` plain file names in the bag's folder (nothing in a bag names another file).

    Raises:
        BagError: naming the file and what is wrong.
    """
    import yaml

    try:
        raw = metadata.read_bytes()
    except OSError as exc:
        raise BagError(f"{metadata}: cannot be read: {exc.strerror or exc}") from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise BagError(f"{metadata}: not a rosbag2 metadata file: not UTF-8 text (byte {raw[exc.start]:#04x} "
                       f"at offset {exc.start})") from exc
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise BagError(f"{metadata}: not a rosbag2 metadata file: not YAML ({type(exc).__name__}: {exc})"
                       ) from exc
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{metadata}: not a rosbag2 metadata file (no rosbag2_bagfile_information mapping)")
    files = info.get("relative_file_paths", [])
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise BagError(f"{metadata}: not a rosbag2 metadata file (relative_file_paths: not a list of names)")
    for name in files:
        if name != Path(name).name or name in ("", ".", ".."):
            raise BagError(f"{metadata}: lists {name!r}, which is not a file in the bag's folder")
    return info


def _check_summary(bag: Bag, metadata: Path) -> None:
    """metadata.yaml must say what the MCAP files' summaries (CRC-checked) say: the same topics, types and
    message counts."""
    from mcap.reader import make_reader

    counts: dict[str, int] = {}
    types: dict[str, str] = {}
    for file in bag.files:
        try:
            with file.open("rb") as f:
                summary = make_reader(f, validate_crcs=True).get_summary()
        except Exception as exc:  # a damaged summary the CRC did not cover (a bag written without CRCs)
            raise BagError(f"{file}: damaged summary: {type(exc).__name__}: {exc}") from exc
        if summary is None or summary.statistics is None:
            raise BagError(f"{file}: no summary statistics: `pi2 bag recover {bag.path} --out DIR` rebuilds")
        for cid, n in summary.statistics.channel_message_counts.items():
            channel = summary.channels.get(cid)
            if channel is None or channel.schema_id not in summary.schemas:
                raise BagError(f"{file}: damaged summary: statistics for an unknown channel {cid}")
            counts[channel.topic] = counts.get(channel.topic, 0) + n
            types[channel.topic] = summary.schemas[channel.schema_id].name
    listed = {t.name: (t.msgtype, t.count) for t in bag.topics.values()}
    found = {t: (types[t], counts[t]) for t in counts}
    if listed != found:
        wrong = sorted(t for t in set(listed) | set(found) if listed.get(t) != found.get(t))
        raise BagError(f"{metadata}: disagrees with the MCAP file on {', '.join(wrong)}: metadata.yaml says "
                       f"{', '.join(f'{listed.get(t)}' for t in wrong)}, the MCAP summary "
                       f"{', '.join(f'{found.get(t)}' for t in wrong)}")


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
    if not TASK_NAME.fullmatch(info.task):
        raise BagError(f"{bag.path}: RunInfo names the task {info.task[:80]!r}, which is not a task name")
    bag.run_info = info
    return info
