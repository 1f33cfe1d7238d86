"""Checks of an HDF5 file before h5py opens it, and HDF5 errors as one-line reasons.

Used by both the reader (:mod:`t1taichi.io.trajectory`) and the writer
(:mod:`t1taichi.io.recorder`): a truncated file, or one that a killed SWMR writer left, is
recognised from its superblock without asking HDF5, which can retry for minutes.
"""

from __future__ import annotations

import time
from pathlib import Path

from t1taichi.errors import InputError

__all__ = ["check_superblock", "hdf5_reason"]


def hdf5_reason(err: BaseException) -> str:
    """The innermost HDF5 reason of an h5py error, on one line."""
    text = " ".join(str(err).split())
    start, end = text.find("("), text.rfind(")")
    if 0 <= start < end:
        text = text[start + 1: end]
    return text or type(err).__name__


_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_CATCH_UP_SECONDS = 2.0      # how long a writer's file may lag behind its superblock
_WRITE_FLAGS = 0x05          # superblock v3 file consistency flags: open for writing, for SWMR
_SWMR_WRITE_FLAG = 0x04


def check_superblock(path: Path) -> bool:
    """Refuse a truncated file; return whether a SWMR writer has it open (or was killed).

    HDF5 checks truncation itself, except for a file that a SWMR writer never closed; and a
    SWMR reader of such a file, if it is also truncated, can spend many minutes retrying reads
    of the missing metadata.  The end-of-file address and the file consistency flags sit at
    fixed places in superblocks of versions 2 and 3 (HDF5 file format specification,
    "Superblock"); older versions are left to HDF5.  While a live writer flushes, its
    superblock may record a larger file than there is yet (by the time its flush is done, the
    file has caught up), so a file marked as open for writing gets some time to catch up
    before it is called truncated.

    Raises
    ------
    InputError
        The file is shorter than its superblock records.
    """
    deadline = time.monotonic() + _CATCH_UP_SECONDS
    while True:
        size, (stored, flags) = path.stat().st_size, _superblock(path)
        if stored is None or 0 <= stored <= size:
            return bool(flags & _SWMR_WRITE_FLAG)
        if not flags & _WRITE_FLAGS or time.monotonic() > deadline:
            break
        time.sleep(0.01)
    if stored < 0:
        raise InputError(f"{path}: truncated: the file ends inside its HDF5 superblock")
    raise InputError(f"{path}: truncated: the file has {size} bytes but its HDF5 superblock "
                     f"records {stored} (was it cut off, or copied while being written?)")


def _superblock(path: Path) -> tuple[int | None, int]:
    """(end of file or None; -1: cut inside the superblock, consistency flags) of a file."""
    size = path.stat().st_size
    with path.open("rb") as fh:
        offset = 0
        while offset + 12 <= size:           # the superblock is at 0, 512, 1024, 2048, ...
            fh.seek(offset)
            head = fh.read(12)
            if head[:8] == _SIGNATURE:
                break
            offset = 512 if offset == 0 else 2 * offset
        else:
            return None, 0
        version, width, flags = head[8], head[9], head[11]
        if version < 2 or width not in (2, 4, 8):
            return None, 0
        fields = fh.read(3 * width)
    if len(fields) < 3 * width:
        return -1, flags
    base = int.from_bytes(fields[:width], "little")
    eof = int.from_bytes(fields[2 * width:], "little")
    return (None if eof == (1 << 8 * width) - 1 else base + eof), flags
