"""CRC-32 checksums of a bag's MCAP file: written by the recorder, verified by every reader.

MCAP has three (all CRC-32, zlib's): each chunk's ``uncompressed_crc`` over its records, the DataEnd
record's ``data_section_crc`` over every byte of the file before it, and the footer's ``summary_crc`` over
the summary section and the footer up to that field. Together they cover every byte of the file but the
closing magic; 0 means "not computed". rosbags 0.11.9's writer writes 0 in all three, so the recorder fills
them in: :func:`write_chunk_crcs` makes the writer fill in each chunk's, :func:`seal` the other two once
the file is closed.
:func:`verify` checks the data section and summary CRCs of a closed file; rosbags' and the ``mcap``
library's readers (``validate_crcs=True``) check each chunk's CRC as they read the chunk.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path
from typing import Any, BinaryIO

__all__ = ["IntegrityError", "chunk_crc_offset", "seal", "verify", "write_chunk_crcs"]

MAGIC = b"\x89MCAP0\r\n"
_FOOTER = struct.Struct("<BQQQI")  # opcode 0x02, length 20, summary_start, summary_offset_start, summary_crc
_DATA_END = struct.Struct("<BQI")  # opcode 0x0F, length 4, data_section_crc
_BLOCK = 1 << 20


class IntegrityError(ValueError):
    """The file's structure or one of its checksums is wrong; the text says which."""


def chunk_crc_offset(chunk_start: int) -> int:
    """File offset of the ``uncompressed_crc`` field of the Chunk record that starts at ``chunk_start``
    (opcode, record length, message start and end time, uncompressed size, then the CRC)."""
    return chunk_start + 1 + 8 + 8 + 8 + 8


def write_chunk_crcs(storage: Any) -> None:
    """Make rosbags' MCAP writer (``Writer.storage`` of rosbags 0.11.9, pinned) fill in each chunk's CRC,
    which it writes as 0: computed over the pending chunk's records, written into the chunk record just
    closed. The writer's own calls of ``close_chunk`` (a chunk over 1 MB, the last one at close) go through
    the instance attribute too."""
    close_chunk = storage.close_chunk

    def close_chunk_with_crc() -> None:
        crc = zlib.crc32(storage.chunk.bio.getbuffer())
        start = storage.bio.tell()
        close_chunk()
        end = storage.bio.tell()
        storage.bio.seek(chunk_crc_offset(start))
        storage.bio.write(struct.pack("<I", crc))
        storage.bio.seek(end)

    storage.close_chunk = close_chunk_with_crc


def _crc(f: BinaryIO, start: int, end: int) -> int:
    crc = 0
    f.seek(start)
    left = end - start
    while left > 0:
        block = f.read(min(_BLOCK, left))
        if not block:
            raise IntegrityError(f"the file ends at {f.tell()} bytes, inside the CRC's range {start}-{end}")
        crc = zlib.crc32(block, crc)
        left -= len(block)
    return crc


def _layout(f: BinaryIO) -> tuple[int, int, int, int, int]:
    """(file size, footer offset, summary_start, data_end offset, data_section_crc field's value) of a
    closed MCAP file, every field checked against the format."""
    f.seek(0, 2)
    size = f.tell()
    if size < len(MAGIC) * 2 + _FOOTER.size + _DATA_END.size:
        raise IntegrityError(f"{size} bytes: too short for an MCAP file")
    f.seek(0)
    if f.read(len(MAGIC)) != MAGIC:
        raise IntegrityError("no MCAP magic at its start")
    footer_at = size - len(MAGIC) - _FOOTER.size
    f.seek(footer_at)
    opcode, length, summary_start, summary_offset_start, _ = _FOOTER.unpack(f.read(_FOOTER.size))
    if f.read(len(MAGIC)) != MAGIC:
        raise IntegrityError("no MCAP magic at its end")
    if opcode != 0x02 or length != 20:
        raise IntegrityError(f"damaged footer (opcode {opcode:#x}, length {length})")
    data_end_at = (summary_start or footer_at) - _DATA_END.size
    if not (len(MAGIC) <= data_end_at and summary_start <= footer_at and summary_offset_start <= footer_at):
        raise IntegrityError(f"damaged footer (summary at {summary_start}, offsets at "
                             f"{summary_offset_start}, file of {size} bytes)")
    f.seek(data_end_at)
    opcode, length, data_crc = _DATA_END.unpack(f.read(_DATA_END.size))
    if opcode != 0x0F or length != 4:
        raise IntegrityError(f"no DataEnd record before the summary (opcode {opcode:#x} at {data_end_at})")
    return size, footer_at, summary_start, data_end_at, data_crc


def _summary_end(footer_at: int) -> int:
    """The summary CRC covers the summary and the footer up to (without) its summary_crc field."""
    return footer_at + _FOOTER.size - 4


def seal(path: Path) -> None:
    """Write the data section and summary CRCs of the closed MCAP file ``path``."""
    with Path(path).open("r+b") as f:
        _, footer_at, summary_start, data_end_at, _ = _layout(f)
        data_crc = _crc(f, 0, data_end_at)
        f.seek(data_end_at + 1 + 8)
        f.write(struct.pack("<I", data_crc))
        summary_crc = _crc(f, summary_start, _summary_end(footer_at)) if summary_start else 0
        f.seek(_summary_end(footer_at))
        f.write(struct.pack("<I", summary_crc))


def verify(path: Path, data: bool = True) -> bool:
    """Check the data section (unless not ``data``) and summary CRCs of the closed MCAP file ``path`` (a CRC
    of 0 is not checked). Returns whether every CRC checked was present.

    Raises:
        IntegrityError: a checksum that does not match, or a damaged footer, DataEnd or magic.
    """
    with Path(path).open("rb") as f:
        _, footer_at, summary_start, data_end_at, data_crc = _layout(f)
        f.seek(_summary_end(footer_at))
        (summary_crc,) = struct.unpack("<I", f.read(4))
        if data and data_crc and _crc(f, 0, data_end_at) != data_crc:
            raise IntegrityError("damaged data: the data section's CRC does not match")
        if summary_crc and _crc(f, summary_start, _summary_end(footer_at)) != summary_crc:
            raise IntegrityError("damaged summary: the summary section's CRC does not match")
    return bool(summary_crc and (data_crc or not data))
