"""Speech audio: load any file as mono samples, and MFCC + delta features at the motion frame rate.

numba (used by librosa) compiles on first use and caches the result in ``NUMBA_CACHE_DIR``; the
default location sits inside the installed package, which may be read-only, so point it at the
user's cache folder unless the caller chose one. This must happen before librosa is imported.
"""

import os
from pathlib import Path

os.environ.setdefault(
    "NUMBA_CACHE_DIR",
    str(Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "gesture" / "numba"),
)

from gesture.audio.features import (  # noqa: E402
    audio_features_from_samples,
    extract_audio_features,
    feature_frame_count,
)
from gesture.audio.loading import load_audio, read_audio, resample_audio  # noqa: E402

__all__ = [
    "audio_features_from_samples",
    "extract_audio_features",
    "feature_frame_count",
    "load_audio",
    "read_audio",
    "resample_audio",
]
