"""Dataset layouts: each module turns a root folder into the `Recording`s of a split
(`gesture.data.layouts.recordings`); conf/data/layout/ picks one (`data/layout=NAME`)."""

from __future__ import annotations

from gesture.data.layouts.genea2022 import Genea2022Layout
from gesture.data.layouts.recordings import Layout
from gesture.errors import InputError


def resolve_layout(layout: Layout | str | None) -> Layout:
    """The layout to use (None: GENEA 2022); InputError for a name, which `data.layout=NAME` gives
    where the config group `data/layout=NAME` was meant."""
    if isinstance(layout, str):
        raise InputError(
            f"data.layout={layout}: a layout is a config group: pick it with data/layout={layout} "
            "(conf/data/layout/)"
        )
    return Genea2022Layout() if layout is None else layout
