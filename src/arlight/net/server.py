"""Publishing LightModels over WebSockets to any number of clients (thesis 5.1.2, 5.7).

Semantics: the model is encoded once and sent to all; latest wins (every client has a one-slot
mailbox, so a slow client never blocks the server or other clients, it just skips to the newest
model); a client that joins late gets the current model at once.

Security: binds to localhost unless told otherwise; every connection must present the token
(``?token=...`` or ``Authorization: Bearer ...``) or is refused with HTTP 401; incoming frames
are limited to ``MAX_CLIENT_MESSAGE`` bytes and clients have nothing to say but a short text
``hello``: anything else closes that client (policy violation) and only that client. Nothing
is ever deserialised from a client.
"""

from __future__ import annotations

import asyncio
import hmac
import logging
from dataclasses import dataclass, field
from http import HTTPStatus
from urllib.parse import parse_qs, urlsplit

from websockets.asyncio.server import ServerConnection, serve
from websockets.exceptions import ConnectionClosed

log = logging.getLogger(__name__)

MAX_CLIENT_MESSAGE = 256
MAX_MODEL_MESSAGE = 1 << 20


def presented_token(connection: ServerConnection, request) -> str | None:
    """The token of a handshake request: query parameter ``token`` or a Bearer header."""
    query = parse_qs(urlsplit(request.path).query)
    if "token" in query:
        return query["token"][0]
    header = request.headers.get("Authorization", "")
    return header[7:] if header.startswith("Bearer ") else None


@dataclass
class _Mailbox:
    """A client's one-slot mailbox: the newest message not yet sent."""

    message: bytes | None = None
    ready: asyncio.Event = field(default_factory=asyncio.Event)


class LightModelServer:
    """``async with LightModelServer(token) as server: await server.publish(message)``."""

    def __init__(self, token: str, host: str = "127.0.0.1", port: int = 8765) -> None:
        if not token:
            raise ValueError("a non-empty token is required")
        self.token, self.host, self.port = token, host, port
        self.current: bytes | None = None
        self._mailboxes: dict[ServerConnection, _Mailbox] = {}
        self._server = None
        self.refused = 0
        self.closed_for_misbehaviour = 0

    @property
    def clients(self) -> int:
        return len(self._mailboxes)

    async def __aenter__(self) -> "LightModelServer":
        self._server = await serve(self._handle, self.host, self.port, process_request=self._authorise,
                                   max_size=MAX_CLIENT_MESSAGE, compression=None, ping_interval=5,
                                   ping_timeout=10)
        self.port = self._server.sockets[0].getsockname()[1]
        return self

    async def __aexit__(self, *exc) -> None:
        self._server.close()
        await self._server.wait_closed()

    def _authorise(self, connection: ServerConnection, request):
        token = presented_token(connection, request)
        if token is None or not hmac.compare_digest(token.encode(), self.token.encode()):
            self.refused += 1
            return connection.respond(HTTPStatus.UNAUTHORIZED, "a valid token is required\n")
        return None

    def publish(self, message: bytes) -> None:
        """Make ``message`` the current model and put it in every client's mailbox (never blocks)."""
        if len(message) > MAX_MODEL_MESSAGE:
            raise ValueError(f"a model message may have at most {MAX_MODEL_MESSAGE} bytes")
        self.current = message
        for mailbox in self._mailboxes.values():
            mailbox.message = message
            mailbox.ready.set()

    async def _handle(self, connection: ServerConnection) -> None:
        mailbox = _Mailbox()
        self._mailboxes[connection] = mailbox
        if self.current is not None:  # late joiners get the current model at once
            mailbox.message = self.current
            mailbox.ready.set()
        sender = asyncio.create_task(self._send(connection, mailbox))
        try:
            async for incoming in connection:
                if incoming != "hello":
                    self.closed_for_misbehaviour += 1
                    await connection.close(1008, "clients may only say hello")
                    break
        except ConnectionClosed:
            pass
        finally:
            sender.cancel()
            del self._mailboxes[connection]

    async def _send(self, connection: ServerConnection, mailbox: _Mailbox) -> None:
        try:
            while True:
                await mailbox.ready.wait()
                mailbox.ready.clear()
                message, mailbox.message = mailbox.message, None
                if message is not None:
                    await connection.send(message)
        except ConnectionClosed:
            pass
