"""Subscribing to a LightModel server: the newest model, sequence gaps, reconnection with back-off.

    client = LightModelClient("ws://127.0.0.1:8765", token)
    task = asyncio.create_task(client.run())
    ... model = client.latest ...
    client.stop(); await task
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from urllib.parse import urlencode

from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, InvalidStatus

from arlight.dnfi.codec import LightModelError, decode
from arlight.dnfi.light_model import LightModel
from arlight.net.server import MAX_MODEL_MESSAGE

log = logging.getLogger(__name__)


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

    async def run(self) -> None:
        """Receive until :meth:`stop`; reconnect with exponential back-off when the server goes away."""
        wait = self.backoff[0]
        while not self._stopping.is_set():
            try:
                async with connect(self.url, max_size=MAX_MODEL_MESSAGE, compression=None, open_timeout=2) as socket:
                    wait = self.backoff[0]
                    receiving = asyncio.create_task(self._receive(socket))
                    stopping = asyncio.create_task(self._stopping.wait())
                    await asyncio.wait({receiving, stopping}, return_when=asyncio.FIRST_COMPLETED)
                    for task in (receiving, stopping):
                        task.cancel()
            except InvalidStatus as error:
                if error.response.status_code == 401:
                    self.refused = True
                    log.error("server refused the token")
                    return
            except (OSError, ConnectionClosed, asyncio.TimeoutError, TimeoutError):
                pass
            if self._stopping.is_set():
                return
            self.reconnects += 1
            try:
                await asyncio.wait_for(self._stopping.wait(), timeout=wait)
            except (asyncio.TimeoutError, TimeoutError):
                pass
            wait = min(wait * 2, self.backoff[1])

    async def _receive(self, socket) -> None:
        try:
            async for message in socket:
                arrived = time.time()
                try:
                    model = decode(message)
                except (LightModelError, TypeError):
                    self.malformed += 1
                    continue
                if self.latest is not None and model.sequence > self.latest.sequence + 1:
                    self.missed += model.sequence - self.latest.sequence - 1
                self.latest = model
                self.received += 1
                if self.on_model is not None:
                    self.on_model(model, arrived)
        except ConnectionClosed:
            pass
