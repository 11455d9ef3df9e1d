"""Content digests of input files, remembered in the cache folder so that a warm start reads only
small files.

A file is hashed once per (path, size, mtime, ctime, inode), remembered in `digests.json` in the
cache folder: the ctime cannot be set and moves on any write or `utime`, so a same-size copy with its
mtime kept (`cp -p`, `rsync -t`, `tar x`) is hashed again. A file changed less than `RACY_S` before
it is hashed is not remembered (it could change again within the timestamp granularity unnoticed).
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from pathlib import Path

from gesture.files import atomic_write_bytes

log = logging.getLogger(__name__)

_DIGEST_INDEX = "digests.json"
RACY_S = 2.0
"""Seconds since a file's last change (ctime or mtime) below which its digest is not remembered:
coarser than any file system's timestamps (FAT's mtime: 2 s)."""


class FileDigests:
    """Content digests of input files, remembered per (path, size, mtime_ns, ctime_ns, inode) in
    the cache folder."""

    def __init__(self, cache_dir: Path):
        self._path = cache_dir / _DIGEST_INDEX
        self._known: dict[str, list] = {}
        if self._path.exists():
            try:
                self._known = json.loads(self._path.read_text())
            except (OSError, json.JSONDecodeError):
                log.warning("%s is unreadable; input files will be hashed again", self._path)
        self._dirty = False

    def digest(self, path: Path) -> str:
        """blake2b hex digest of the file's bytes."""
        stat = path.stat()
        key = str(path.resolve())
        stamp = [stat.st_size, stat.st_mtime_ns, stat.st_ctime_ns, stat.st_ino]
        known = self._known.get(key)
        if known is not None and known[:-1] == stamp:
            return known[-1]
        h = hashlib.blake2b(digest_size=20)
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 22), b""):
                h.update(block)
        value = h.hexdigest()
        if time.time_ns() - max(stat.st_mtime_ns, stat.st_ctime_ns) >= RACY_S * 1e9:
            self._known[key] = [*stamp, value]
            self._dirty = True
        elif self._known.pop(key, None) is not None:
            self._dirty = True
        return value

    def save(self) -> None:
        if self._dirty:
            atomic_write_bytes(self._path, json.dumps(self._known).encode())
            self._dirty = False
