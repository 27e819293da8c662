"""Subscribing to a LightModel server: the newest model, sequence gaps, reconnection with back-off.

    client = LightModelClient("ws://127.0.0.1:8765", token)
    task = asyncio.create_task(client.run())
    ... model = client.latest ...
    client.stop(); await task

Every binary frame is one model (the server never fragments); a frame that does not decode, or
a fragmented or text frame, is counted in ``malformed`` and skipped.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from http import HTTPStatus
from urllib.parse import urlencode

from picows import WSCloseCode, WSError, WSFrame, WSInvalidStatusError, WSListener, WSMsgType, WSTransport, ws_connect

from arlight.dnfi.codec import LightModelError, decode
from arlight.dnfi.light_model import LightModel
from arlight.net.server import MAX_MODEL_MESSAGE, answer_close

log = logging.getLogger(__name__)


class _Receiver(WSListener):
    """Decodes each binary frame of one connection into its client."""

    def __init__(self, client: "LightModelClient") -> None:
        self.client = client

    def on_ws_frame(self, transport: WSTransport, frame: WSFrame) -> None:
        if answer_close(transport, frame) or frame.msg_type in (WSMsgType.PING, WSMsgType.PONG):
            return
        arrived = time.time()
        if frame.msg_type != WSMsgType.BINARY or not frame.fin:
            self.client.malformed += 1
            return
        try:
            model = decode(frame.get_payload_as_bytes())
        except LightModelError:
            self.client.malformed += 1
            return
        self.client._accept(model, arrived)


class LightModelClient:
    """Keeps the newest model of a server; counts gaps in the sequence and malformed messages.

    on_model: called with each decoded model and its arrival time (``time.time()``).
    backoff: first and largest wait between reconnection attempts, seconds.
    """

    def __init__(self, url: str, token: str, on_model: Callable[[LightModel, float], None] | None = None,
                 backoff: tuple[float, float] = (0.05, 1.0)) -> None:
        separator = "&" if "?" in url else "?"
        self.url = f"{url}{separator}{urlencode({'token': token})}"
        self.on_model, self.backoff = on_model, backoff
        self.latest: LightModel | None = None
        self.received = self.missed = self.malformed = self.reconnects = 0
        self.refused = False
        self._stopping = asyncio.Event()

    def stop(self) -> None:
        self._stopping.set()

    def _accept(self, model: LightModel, arrived: float) -> None:
        if self.latest is not None and model.sequence > self.latest.sequence + 1:
            self.missed += model.sequence - self.latest.sequence - 1
        self.latest = model
        self.received += 1
        if self.on_model is not None:
            self.on_model(model, arrived)

    async def run(self) -> None:
        """Receive until :meth:`stop`; reconnect with exponential back-off when the server goes away."""
        wait = self.backoff[0]
        while not self._stopping.is_set():
            try:
                transport, _ = await ws_connect(lambda: _Receiver(self), self.url, max_frame_size=MAX_MODEL_MESSAGE,
                                                websocket_handshake_timeout=2)
                wait = self.backoff[0]
                await self._until_stopped_or_disconnected(transport)
            except WSInvalidStatusError as error:
                if error.response is not None and error.response.status == HTTPStatus.UNAUTHORIZED:
                    self.refused = True
                    log.error("server refused the token")
                    return
            except (OSError, WSError, asyncio.TimeoutError, TimeoutError):
                pass
            if self._stopping.is_set():
                return
            self.reconnects += 1
            try:
                await asyncio.wait_for(self._stopping.wait(), timeout=wait)
            except (asyncio.TimeoutError, TimeoutError):
                pass
            wait = min(wait * 2, self.backoff[1])

    async def _until_stopped_or_disconnected(self, transport: WSTransport) -> None:
        stopping = asyncio.create_task(self._stopping.wait())
        disconnected = asyncio.create_task(transport.wait_disconnected())
        await asyncio.wait({stopping, disconnected}, return_when=asyncio.FIRST_COMPLETED)
        if self._stopping.is_set():
            transport.send_close(WSCloseCode.OK)
            transport.disconnect()
        for task in (stopping, disconnected):
            task.cancel()
