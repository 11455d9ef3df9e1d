"""The pages' files (`gesture/web/static/`, package data): their bytes and content types, for the
viewer's HTTP server and for the live page that `gesture.serve` serves beside its WebSocket."""

from __future__ import annotations

from importlib import resources

CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
}
"""The content type of each kind of page file; a file of another kind is not served."""
LIVE_PAGE = "live.html"
VIEWER_PAGE = "viewer.html"
VIEWER_ONLY = (VIEWER_PAGE, "viewer.js")
"""The viewer's own files: the streaming server's port does not serve them (404)."""
MISSING = ""
"""A page file name that no file has (`page_file` answers None: 404)."""


def page_file(name: str) -> tuple[bytes, str] | None:
    """`(bytes, content type)` of the static file called `name` (a bare file name such as
    "viewer.js"); None for a name with a folder in it, of a kind not in CONTENT_TYPES, or absent."""
    if "/" in name or "\\" in name or name.startswith("."):
        return None
    kind = CONTENT_TYPES.get(name[name.rfind(".") :] if "." in name else "")
    entry = resources.files("gesture.web").joinpath("static", name)
    if kind is None or not entry.is_file():
        return None
    return entry.read_bytes(), kind


def live_page_path(path: str) -> str | None:
    """The static file a request for `path` on the streaming server's port gets (the live page at
    "/" and "/live", its scripts at "/static/NAME", MISSING, a name no file has, for the viewer's
    own files, which cannot work there); None for any other path."""
    route = path.split("?", 1)[0]
    if route in ("/", "/live"):
        return LIVE_PAGE
    if route.startswith("/static/"):
        name = route.removeprefix("/static/")
        return MISSING if name in VIEWER_ONLY else name
    return None
