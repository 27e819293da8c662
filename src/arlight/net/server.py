"""Publishing LightModels over WebSockets to any number of clients (thesis 5.1.2, 5.7).

Semantics: the model is encoded once and written to every client as one binary frame; latest
wins: when a client's socket buffer passes its high-water mark (the client reads slowly) the
server stops writing to it and keeps only the newest model for it, sent when the buffer drains,
so a slow client never blocks the server or other clients and never receives a stale backlog;
a client that joins late gets the current model at once.

Security: binds to localhost unless told otherwise; every connection must present the token
(``?token=...`` or ``Authorization: Bearer ...``) or is refused with HTTP 401; incoming frames
are limited to ``MAX_CLIENT_MESSAGE`` bytes (a larger one closes that client with 1009) and
clients have nothing to say but a short text ``hello``: anything else closes that client
(1008, policy violation) and only that client. Nothing is ever deserialised from a client.

The WebSocket layer is picows (Cython, callbacks instead of a task per connection): with it one
core fans a 652-byte model out to 1,000 clients 30 times a second at about a fifth of its time.
"""

from __future__ import annotations

import asyncio
import hmac
import logging
from http import HTTPStatus
from urllib.parse import parse_qs, urlsplit

from picows import (
    WSCloseCode,
    WSFrame,
    WSListener,
    WSMsgType,
    WSTransport,
    WSUpgradeRequest,
    WSUpgradeResponse,
    WSUpgradeResponseWithListener,
    ws_create_server,
)

log = logging.getLogger(__name__)

MAX_CLIENT_MESSAGE = 256
MAX_MODEL_MESSAGE = 1 << 20
PING_IDLE_S, PING_REPLY_S = 5.0, 5.0  # picows refuses a reply timeout above the idle one


def presented_token(request: WSUpgradeRequest) -> str | None:
    """The token of a handshake request: query parameter ``token`` or a Bearer header."""
    query = parse_qs(urlsplit(request.path.decode("latin-1")).query)
    if "token" in query:
        return query["token"][0]
    header = request.headers.get("Authorization", "")
    return header[7:] if header.startswith("Bearer ") else None


def answer_close(transport: WSTransport, frame: WSFrame) -> bool:
    """Echo a peer's CLOSE frame and disconnect; True when ``frame`` was one."""
    if frame.msg_type != WSMsgType.CLOSE:
        return False
    transport.send_close(frame.get_close_code(), frame.get_close_message())
    transport.disconnect()
    return True


class _Subscriber(WSListener):
    """One client's connection: writes models while its socket drains, else keeps the newest."""

    def __init__(self, server: "LightModelServer") -> None:
        self.server = server
        self.transport: WSTransport | None = None
        self.paused = False
        self.pending: bytes | None = None

    def offer(self, message: bytes) -> None:
        if self.paused:
            self.pending = message
        else:
            self.transport.send(WSMsgType.BINARY, message)

    def on_ws_connected(self, transport: WSTransport) -> None:
        self.transport = transport
        self.server._subscribers.add(self)
        if self.server.current is not None:  # late joiners get the current model at once
            self.offer(self.server.current)

    def on_ws_disconnected(self, transport: WSTransport) -> None:
        self.server._subscribers.discard(self)

    def pause_writing(self) -> None:
        self.paused = True

    def resume_writing(self) -> None:
        self.paused = False
        message, self.pending = self.pending, None
        if message is not None:
            self.offer(message)

    def on_ws_frame(self, transport: WSTransport, frame: WSFrame) -> None:
        if answer_close(transport, frame) or frame.msg_type in (WSMsgType.PING, WSMsgType.PONG):
            return
        if frame.msg_type == WSMsgType.TEXT and frame.fin and frame.get_payload_as_bytes() == b"hello":
            return
        self.server.closed_for_misbehaviour += 1
        transport.send_close(WSCloseCode.POLICY_VIOLATION, b"clients may only say hello")
        transport.disconnect()


class LightModelServer:
    """``async with LightModelServer(token) as server: server.publish(message)``."""

    def __init__(self, token: str, host: str = "127.0.0.1", port: int = 8765) -> None:
        if not token:
            raise ValueError("a non-empty token is required")
        self.token, self.host, self.port = token, host, port
        self.current: bytes | None = None
        self._subscribers: set[_Subscriber] = set()
        self._server: asyncio.Server | None = None
        self.refused = 0
        self.closed_for_misbehaviour = 0

    @property
    def clients(self) -> int:
        return len(self._subscribers)

    @property
    def address(self) -> tuple[str, int]:
        """The bound (host, port)."""
        return self._server.sockets[0].getsockname()[:2]

    async def __aenter__(self) -> "LightModelServer":
        self._server = await ws_create_server(
            self._listener_for, self.host, self.port, max_frame_size=MAX_CLIENT_MESSAGE,
            enable_auto_ping=True, auto_ping_idle_timeout=PING_IDLE_S, auto_ping_reply_timeout=PING_REPLY_S)
        self.port = self.address[1]
        return self

    async def __aexit__(self, *exc) -> None:
        self._server.close()
        for subscriber in list(self._subscribers):
            subscriber.transport.send_close(WSCloseCode.GOING_AWAY, b"server stopping")
            subscriber.transport.disconnect()
        await self._server.wait_closed()

    def _listener_for(self, request: WSUpgradeRequest):
        token = presented_token(request)
        if token is None or not hmac.compare_digest(token.encode(), self.token.encode()):
            self.refused += 1
            refusal = WSUpgradeResponse.create_error_response(HTTPStatus.UNAUTHORIZED, b"a valid token is required\n")
            return WSUpgradeResponseWithListener(refusal, None)
        return _Subscriber(self)

    def publish(self, message: bytes) -> None:
        """Make ``message`` the current model and write it to every client (never blocks)."""
        if len(message) > MAX_MODEL_MESSAGE:
            raise ValueError(f"a model message may have at most {MAX_MODEL_MESSAGE} bytes")
        self.current = message
        for subscriber in tuple(self._subscribers):  # a write may drop a client
            subscriber.offer(message)
