"""The live page on the streaming server's own port: `gesture.serve` answers a plain HTTP GET of
`/`, `/live` or `/static/NAME` (no WebSocket upgrade) with the page's files, so that the page's
WebSocket has the server's origin (docs/viewer.md)."""

from __future__ import annotations

from http import HTTPStatus

from websockets.asyncio.server import ServerConnection
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

from gesture.web.pages import live_page_path, page_file


def live_page_response(connection: ServerConnection, request: Request) -> Response | None:
    """The response to `request` when it asks for one of the live page's files (404 for a missing
    one); None for a WebSocket upgrade (any `Upgrade` header naming websocket, however many there
    are: the handshake then refuses what it cannot take) or another path, which the server handles
    as before."""
    if any(value.strip().lower() == "websocket" for value in request.headers.get_all("Upgrade")):
        return None
    name = live_page_path(request.path)
    if name is None:
        return None
    found = page_file(name)
    if found is None:
        return connection.respond(HTTPStatus.NOT_FOUND, f"{request.path}: no such page file\n")
    body, content_type = found
    headers = Headers(
        [("Content-Type", content_type), ("Content-Length", str(len(body))), ("Cache-Control", "no-store")]
    )
    return Response(HTTPStatus.OK.value, HTTPStatus.OK.phrase, headers, body)
