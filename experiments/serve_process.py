"""A real `python -m gesture.serve` process on a free loopback port, for the tests and benchmarks
that attack or stop one: its URL, everything it printed (and how many bytes), its log file."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
from pathlib import Path

SERVING = re.compile(r"serving .* on (wss?://\S+:\d+) ")
"""The server's log line once it listens (on its stdout, Hydra's console log)."""
START_S = 120.0
"""Seconds a server may take to load its checkpoint and listen."""


class ServerProcess:
    """`python -m gesture.serve checkpoint=... host=127.0.0.1 port=0` with `overrides`, one torch
    thread, its Hydra run folder `folder` (the log file `serve.log` in it). A context manager: it
    starts on entry (RuntimeError with its output when it does not listen within START_S) and is
    stopped on exit (SIGINT, a kill after `stop_s`)."""

    def __init__(self, checkpoint: Path, folder: Path, *overrides: str, stop_s: float = 10.0) -> None:
        self.command = [
            sys.executable, "-m", "gesture.serve", f"checkpoint={checkpoint}", "host=127.0.0.1", "port=0",
            "threads=1", f"hydra.run.dir={folder}", *overrides,
        ]  # fmt: skip
        self.log_file = folder / "serve.log"
        self.stop_s = stop_s
        self.lines: list[str] = []
        self.printed_bytes = 0
        self.url = ""
        self._listening = threading.Event()

    def __enter__(self) -> ServerProcess:
        self.process = subprocess.Popen(
            self.command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            env={**os.environ, "OMP_NUM_THREADS": "1"},
        )  # fmt: skip
        threading.Thread(target=self._read, daemon=True).start()
        if not self._listening.wait(START_S) or not self.url:
            self.stop()
            raise RuntimeError(
                f"`{' '.join(self.command)}` did not start serving; its output:\n{self.output}"
            )
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def _read(self) -> None:
        for line in self.process.stdout:
            self.lines.append(line)
            self.printed_bytes += len(line.encode())
            if match := SERVING.search(line):
                self.url = match[1]
                self._listening.set()
        self._listening.set()

    @property
    def output(self) -> str:
        return "".join(self.lines)

    def log_bytes(self) -> int:
        """Bytes written so far to the log file and to stdout together."""
        return (self.log_file.stat().st_size if self.log_file.exists() else 0) + self.printed_bytes

    def stop(self, stop_signal: int = signal.SIGINT) -> int:
        """Send `stop_signal` (unless it has exited) and wait up to `stop_s` (then kill it): its exit status."""
        if self.process.poll() is None:
            self.process.send_signal(stop_signal)
        try:
            return self.process.wait(self.stop_s)
        except subprocess.TimeoutExpired:
            self.process.kill()
            return self.process.wait()
