"""Cache entries memory-mapped: arrays that view the entry files, shared by the processes of a machine.

`map_member` gives an entry's audio and poses as views over a read-only memory map of its file, so a
process holds only the pages it touches. Each mapped entry holds one open file: `allow_open_files`
raises the soft limit on open files toward the hard one when needed. Arrays viewing an entry pickle
by reference (`MappedSlice`: the entry's path and the array's place in it), so a 'spawn' or
'forkserver' process (DataLoader workers) maps the entry again instead of receiving a copy.
"""

from __future__ import annotations

import io
import logging
import math
import mmap
import resource
import struct
import weakref
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gesture.errors import InputError

log = logging.getLogger(__name__)

_ZIP_LOCAL_HEADER = 30
"""Bytes of a zip local file header before its file name and extra field (PKWARE APPNOTE 4.3.7)."""
_NPY_HEADER_MAX = 1 << 16
"""Bytes that hold any `.npy` header of a cache array (a version 1.0 header is at most 65 KiB)."""
_OPEN_FILES_SPARE = 256
"""Open files a process needs besides its mapped cache entries (interpreter, libraries, loader
workers' pipes), kept free when the open-file limit is checked."""


_MAPPED: dict[int, tuple[weakref.ref, Path, int]] = {}
"""id(mapping) -> (the mapping, the entry file it maps, its first byte's address), for every entry
this process mapped: what `MappedSlice` pickles arrays by."""


def map_entry(path: Path) -> mmap.mmap:
    """A read-only memory map of the whole entry file, remembered (while it lives) for `MappedSlice`."""
    with open(path, "rb") as file:
        mapping = mmap.mmap(file.fileno(), 0, access=mmap.ACCESS_READ)
    address = np.frombuffer(mapping, np.uint8, count=1).ctypes.data
    _MAPPED[id(mapping)] = (weakref.ref(mapping), path, address)
    weakref.finalize(mapping, _MAPPED.pop, id(mapping), None)
    return mapping


@dataclass(frozen=True)
class MappedSlice:
    """Where an array viewing a mapped cache entry lies: the entry file, the byte offset of its first
    element, its shape, strides (bytes) and dtype. `array()` maps the file in this process (once per
    file) and returns the same view; pickling one costs bytes, not the array's contents."""

    path: Path
    offset: int
    shape: tuple[int, ...]
    strides: tuple[int, ...]
    dtype: str

    @staticmethod
    def of(array: np.ndarray) -> MappedSlice | None:
        """The slice `array` views, or None when its memory is not a mapped entry's."""
        base = array
        while isinstance(base, np.ndarray):
            base = base.base
        if isinstance(base, memoryview):
            base = base.obj
        known = _MAPPED.get(id(base))
        if known is None or known[0]() is not base:
            return None
        _, path, address = known
        return MappedSlice(path, array.ctypes.data - address, array.shape, array.strides, array.dtype.str)

    def array(self) -> np.ndarray:
        mapping = _remapped(self.path)
        return np.ndarray(self.shape, self.dtype, buffer=mapping, offset=self.offset, strides=self.strides)


_REMAPPED: dict[Path, mmap.mmap] = {}
"""The entries this process mapped to unpickle `MappedSlice`s, by file."""


def _remapped(path: Path) -> mmap.mmap:
    if path not in _REMAPPED:
        _REMAPPED[path] = map_entry(path)
    return _REMAPPED[path]


def shareable(value: np.ndarray | None) -> np.ndarray | MappedSlice | None:
    """`value` as its `MappedSlice` when it views a mapped entry (to pickle by reference), else itself."""
    if isinstance(value, np.ndarray):
        return MappedSlice.of(value) or value
    return value


def unshared(value: np.ndarray | MappedSlice | None) -> np.ndarray | None:
    """The inverse of `shareable`: the array a `MappedSlice` names (mapped here), else `value`."""
    return value.array() if isinstance(value, MappedSlice) else value


def allow_open_files(entries: int) -> None:
    """Make sure this process may keep `entries` mapped entries open besides `_OPEN_FILES_SPARE` other
    files: raise the soft limit toward the hard one when needed (logged), else an InputError that
    says how many are needed."""
    needed = entries + _OPEN_FILES_SPARE
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft == resource.RLIM_INFINITY or soft >= needed:
        return
    if hard == resource.RLIM_INFINITY or hard >= needed:
        try:
            resource.setrlimit(resource.RLIMIT_NOFILE, (needed, hard))
            log.info(
                "raised the open-file limit from %d to %d for %d cached recordings", soft, needed, entries
            )
            return
        except (ValueError, OSError):  # e.g. macOS caps the soft limit below an unlimited hard one
            pass
    raise InputError(
        f"the feature cache keeps {entries} recordings open: {needed} open files are needed, but this "
        f"process may open {soft} (hard limit {hard}); raise the limit (ulimit -n {needed})"
    )


def map_member(mapping: mmap.mmap, info: zipfile.ZipInfo) -> np.ndarray:
    """The `.npy` member `info` of the uncompressed `.npz` (as `np.savez` writes it) that `mapping`
    maps, as a read-only array over the mapped bytes where the member lies in the file: reading a
    slice reads only those pages, and every process that maps the entry shares one copy through the
    page cache. ValueError for a compressed or malformed member."""
    if info.compress_type != zipfile.ZIP_STORED:
        raise ValueError(f"member {info.filename} is compressed")
    start = info.header_offset
    local = mapping[start : start + _ZIP_LOCAL_HEADER]
    if local[:4] != b"PK\x03\x04":
        raise ValueError(f"member {info.filename} has no local zip header")
    name_length, extra_length = struct.unpack("<HH", local[26:30])
    data_start = start + _ZIP_LOCAL_HEADER + name_length + extra_length
    member = io.BytesIO(mapping[data_start : data_start + _NPY_HEADER_MAX])  # the header's pages only
    version = np.lib.format.read_magic(member)
    if version == (1, 0):
        shape, fortran_order, dtype = np.lib.format.read_array_header_1_0(member)
    elif version == (2, 0):
        shape, fortran_order, dtype = np.lib.format.read_array_header_2_0(member)
    else:
        raise ValueError(f"member {info.filename} has .npy version {version}")
    offset = data_start + member.tell()
    values = np.frombuffer(mapping, dtype=dtype, count=math.prod(shape), offset=offset)
    return values.reshape(shape, order="F" if fortran_order else "C")
