"""Who may use the streaming server: allowed page origins, an optional shared token, TLS (docs/streaming.md)."""

from __future__ import annotations

import hmac
import ipaddress
import ssl
from pathlib import Path

from gesture.errors import InputError

ANY_PORT = ":*"
"""An `allowed_origins` entry that ends so matches its scheme and host at any port."""


class AccessPolicy:
    """`allowed_origins` (exact Origin values, `scheme://host:*` for any port, None for clients that
    send no Origin) and the shared `token` a header must carry (None: no token asked)."""

    def __init__(self, allowed_origins: list[str | None], token: str | None) -> None:
        self.exact = {origin for origin in allowed_origins if origin is None or not origin.endswith(ANY_PORT)}
        self.any_port = tuple(
            o.removesuffix("*") for o in allowed_origins if o is not None and o.endswith(ANY_PORT)
        )
        self.token = token

    def allow(self, origin: str) -> None:
        """Let pages of `origin` (exact) connect too: the server's own, for the live page it serves."""
        self.exact.add(origin)

    def origin_allowed(self, origin: str | None) -> bool:
        """Whether a handshake with this Origin header (None: none) may open a connection."""
        if origin in self.exact:
            return True
        if origin is None:
            return False
        return any(origin == prefix[:-1] or _port_after(origin, prefix) for prefix in self.any_port)

    def token_matches(self, given: str | None) -> bool:
        """Whether a header's token lets its stream in (always, with no token asked); compared as
        bytes, a lone surrogate (JSON's "\\ud800") encoded as it is, so that it only fails to match."""
        if self.token is None:
            return True
        return given is not None and hmac.compare_digest(
            given.encode("utf-8", "surrogatepass"), self.token.encode("utf-8", "surrogatepass")
        )


def _port_after(origin: str, prefix: str) -> bool:
    """Whether `origin` is `prefix` (`scheme://host:`) followed by a port number."""
    port = origin.removeprefix(prefix)
    return origin.startswith(prefix) and port.isdigit() and len(port) <= 5


def read_token(token: str | None, token_file: str | None) -> str | None:
    """The shared token: `token`, or the stripped text of `token_file`; InputError for both, an
    unreadable file or an empty token."""
    if token is not None and token_file is not None:
        raise InputError("give token or token_file, not both")
    if token_file is not None:
        try:
            token = Path(token_file).read_text().strip()
        except (OSError, UnicodeDecodeError) as error:
            raise InputError(f"{token_file}: cannot read the token file: {error}") from None
    if token is not None and not token:
        raise InputError(f"{token_file or 'token'}: the token is empty")
    return token


def any_address(host: str) -> bool:
    """Whether binding `host` listens on every address (0.0.0.0, ::, or empty), so that a page's
    origin may name any of them."""
    return host in ("", "0.0.0.0", "::")


def origin_of(scheme: str, host: str, port: int) -> str:
    """The Origin a browser sends for a page at `scheme://host:port/` (an IPv6 host in brackets)."""
    return f"{scheme}://[{host}]:{port}" if ":" in host else f"{scheme}://{host}:{port}"


def beyond_loopback(host: str) -> bool:
    """Whether binding `host` serves other machines: anything but localhost and 127.0.0.0/8 or ::1."""
    if host == "localhost":
        return False
    try:
        return not ipaddress.ip_address(host).is_loopback
    except ValueError:
        return True


def tls_context(certfile: str | None, keyfile: str | None) -> ssl.SSLContext | None:
    """A server TLS context of the PEM certificate chain and key (None without them); InputError
    naming the files when they cannot be loaded."""
    if certfile is None or keyfile is None:
        return None
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    try:
        context.load_cert_chain(certfile, keyfile)
    except (OSError, ssl.SSLError) as error:
        raise InputError(f"{certfile}, {keyfile}: cannot load the TLS certificate and key: {error}") from None
    return context
