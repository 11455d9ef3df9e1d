"""The server's log lines at a bounded rate: a token bucket that counts the lines it leaves out."""

from __future__ import annotations

import time


class LineLimiter:
    """Allows at most `burst` lines at once and `per_s` lines per second on average."""

    def __init__(self, burst: int, per_s: float) -> None:
        self.burst = burst
        self.per_s = per_s
        self._tokens = float(burst)
        self._last = time.monotonic()
        self.left_out = 0  # lines refused since the last one allowed

    def allow(self) -> str | None:
        """None when the line must be left out (counted); else what to append to it: a note of how
        many lines were left out before it ("" for none)."""
        now = time.monotonic()
        self._tokens = min(self.burst, self._tokens + (now - self._last) * self.per_s)
        self._last = now
        if self._tokens < 1:
            self.left_out += 1
            return None
        self._tokens -= 1
        left_out, self.left_out = self.left_out, 0
        return f" ({left_out} lines like it left out before this one: log_lines_per_s)" if left_out else ""
