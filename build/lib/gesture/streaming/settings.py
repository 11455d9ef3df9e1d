"""The streaming server's settings (conf/serve.yaml): typed by OmegaConf, their ranges checked here."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Optional

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import MissingMandatoryValue, ValidationError

from gesture.errors import InputError
from gesture.streaming.protocol import StreamLimits

POSITIVE = (
    "tick_ms", "max_tick_audio_s", "min_message_s", "idle_timeout_s", "header_timeout_s", "close_timeout_s",
    "max_connections", "max_queue", "max_message_bytes", "max_message_s", "max_amplitude", "max_channels",
    "max_text_bytes", "max_json_depth", "max_number_chars", "excerpt_chars", "max_connections_per_peer",
    "min_audio_fraction", "log_lines_burst", "log_lines_per_s", "log_min_audio_s", "lateness_bins_per_decade",
    "lag_blocks", "capacity_repeats", "capacity_tick_streams", "capacity_margin", "int8_advice_below",
)  # fmt: skip
"""The settings that must be finite and above 0."""


@dataclass(frozen=True)
class ServeSettings(StreamLimits):
    """The server's settings: what a client may ask for and send, and the server's own limits, named
    and in the units of conf/serve.yaml, which says what each does (bytes, seconds, Hz; `tick_ms` in
    milliseconds); InputError naming one out of range."""

    threads: int
    max_message_bytes: int
    unread_message_bytes: int
    read_ahead_s: float
    min_message_s: float
    close_timeout_s: float
    tick_ms: float
    max_tick_audio_s: float
    max_connections: int
    max_queue: int
    behind_s: float
    idle_timeout_s: float
    header_timeout_s: float
    min_audio_fraction: float
    max_connections_per_peer: int
    log_lines_burst: int
    log_lines_per_s: float
    log_min_audio_s: float
    lateness_bins_per_decade: int
    lag_blocks: int
    allowed_origins: list[Optional[str]]  # noqa: UP045 (OmegaConf types no `str | None`)
    token: Optional[str]  # noqa: UP045
    token_file: Optional[str]  # noqa: UP045
    certfile: Optional[str]  # noqa: UP045
    keyfile: Optional[str]  # noqa: UP045
    capacity_probe_s: float
    capacity_warmup: int
    capacity_repeats: int
    capacity_tick_streams: int
    capacity_margin: float
    int8_advice_below: int

    def __post_init__(self) -> None:
        if self.threads < 1:
            raise InputError(f"threads must be at least 1, got {self.threads}")
        if self.unread_message_bytes < self.max_message_bytes:
            raise InputError(
                f"unread_message_bytes ({self.unread_message_bytes}) must be at least max_message_bytes "
                f"({self.max_message_bytes})"
            )
        for name in POSITIVE:
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise InputError(f"{name} must be a number above 0, got {value:g}")
        if not self.sample_rates or min(self.sample_rates) < 1:
            raise InputError(
                f"sample_rates must be a list of rates above 0 Hz, got {list(self.sample_rates)}"
            )
        if self.min_audio_fraction > 1:
            raise InputError(
                f"min_audio_fraction must be at most 1 (real time), got {self.min_audio_fraction:g}"
            )
        if (self.certfile is None) != (self.keyfile is None):
            raise InputError("give both certfile and keyfile (TLS), or neither")
        if self.min_message_s > self.max_tick_audio_s:
            raise InputError(
                f"min_message_s ({self.min_message_s:g}) must be at most max_tick_audio_s "
                f"({self.max_tick_audio_s:g}): a tick must take more than one message"
            )
        if (
            not (self.capacity_probe_s >= 0 and math.isfinite(self.capacity_probe_s))
            or self.capacity_warmup < 0
        ):
            raise InputError(
                f"capacity_probe_s and capacity_warmup must be at least 0 (0 s: no probe), got "
                f"{self.capacity_probe_s:g} and {self.capacity_warmup}"
            )
        if self.capacity_tick_streams < 2:
            raise InputError(f"capacity_tick_streams must be at least 2, got {self.capacity_tick_streams}")
        if self.capacity_margin > 1:
            raise InputError(
                f"capacity_margin must be at most 1 (all of a frame's time), got {self.capacity_margin:g}"
            )
        if not self.behind_s >= 0:
            raise InputError(f"behind_s must be at least 0, got {self.behind_s:g}")
        if not self.read_ahead_s >= self.max_tick_audio_s:
            raise InputError(
                f"read_ahead_s ({self.read_ahead_s:g}) must be at least max_tick_audio_s "
                f"({self.max_tick_audio_s:g}): with less read ahead a tick cannot take its share and a "
                "real-time client falls behind"
            )

    @property
    def tick_s(self) -> float:
        """Seconds from one tick's start to the next's."""
        return self.tick_ms / 1000


def settings_from(cfg: DictConfig) -> ServeSettings:
    """The server's settings from its config (conf/serve.yaml; other keys are left out), typed by
    OmegaConf; InputError naming a setting that is missing, not a number of its type, or out of range."""
    given = {setting.name: cfg[setting.name] for setting in fields(ServeSettings) if setting.name in cfg}
    try:
        return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(ServeSettings), given))
    except MissingMandatoryValue as error:
        raise InputError(f"{error.key} is not set: conf/serve.yaml has every setting of the server") from None
    except ValidationError as error:
        raise InputError(f"{error.full_key or error.key}={error.value!r} {_type_problem(error)}") from None


def _type_problem(error: ValidationError) -> str:
    """What a value that OmegaConf refused must be, by its setting's type: a list, a string or null,
    or a number (a float fails only a whole-number setting)."""
    key = str(error.full_key or error.key)
    kind = next((f.type for f in fields(ServeSettings) if f.name == key.split("[")[0]), "")
    if kind.startswith("list") and "[" not in key:
        return "must be a list"
    if "str" in kind:
        return "must be a string or null"
    if isinstance(error.value, float):
        return "must be a whole number (no decimal point)"
    return "is not a number"
