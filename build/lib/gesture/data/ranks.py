"""Which process of a machine fills the shared feature cache, and how the others wait for it.

Under DDP local rank 0 of each machine builds the cache and the statistics while the others wait,
then every process reads the same (memory-mapped) files. A failure in the building process stops
every process with a one-line error: under DDP the files are built in `setup` (`several_processes`;
`prepare_data` then does nothing, as a failure inside Lightning's barrier there would only drop the
others' connection), and `build_then_wait` raises the builder's error in every process.
"""

from __future__ import annotations

from collections.abc import Callable

import torch.distributed as dist

from gesture.errors import InputError


def _processes() -> int:
    return dist.get_world_size() if dist.is_available() and dist.is_initialized() else 1


def several_processes() -> bool:
    """Whether this process is one of several of a distributed run."""
    return _processes() > 1


def build_then_wait(build: Callable[[], None], builds: bool) -> None:
    """Run `build` if `builds` (this process is its machine's first), then wait until every process
    of the run gets here. If `build` raised anywhere, that process raises its own error and the
    others an InputError saying so."""
    error: BaseException | None = None
    if builds:
        try:
            build()
        except Exception as raised:  # re-raised below, once every process knows
            error = raised
    failed = [error is not None]
    if _processes() > 1:
        everyone: list = [None] * _processes()
        dist.all_gather_object(everyone, failed[0])
        failed = everyone
    if error is not None:
        raise error
    if any(failed):
        raise InputError(
            "another process stopped while filling the feature cache (data.cache_dir): see its error above"
        )
