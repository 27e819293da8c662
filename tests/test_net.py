"""The LightModel server and client on loopback: token, latest wins, late joiners, gaps,
misbehaving clients, reconnection."""

import asyncio
import time

import numpy as np
import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, InvalidStatus

from arlight.dnfi.codec import encode
from arlight.dnfi.light_model import LightModel
from arlight.net.client import LightModelClient
from arlight.net.server import LightModelServer

TOKEN = "test-token"


def model(sequence: int, vals: int = 4) -> bytes:
    rng = np.random.default_rng(sequence)
    return encode(LightModel(rng.normal(size=(vals, 3)), np.tile([0, -1.0, 0], (vals, 1)), rng.uniform(size=(vals, 3)),
                             rng.uniform(size=vals), rng.normal(size=(1, 9, 3)), sequence, time.time()))


async def until(condition, timeout=5.0):
    start = time.perf_counter()
    while not condition():
        if time.perf_counter() - start > timeout:
            raise AssertionError("condition not reached in time")
        await asyncio.sleep(0.01)


def test_token_is_required_and_server_binds_to_localhost():
    async def scenario():
        async with LightModelServer(TOKEN, port=0) as server:
            assert server.address[0] == "127.0.0.1"
            with pytest.raises(InvalidStatus) as refused:
                async with connect(f"ws://127.0.0.1:{server.port}"):
                    pass
            assert refused.value.response.status_code == 401
            client = LightModelClient(f"ws://127.0.0.1:{server.port}", "wrong")
            await asyncio.wait_for(client.run(), 5)
            assert client.refused and server.refused == 2
    asyncio.run(scenario())
    with pytest.raises(ValueError):
        LightModelServer("")


def test_late_joiners_get_the_current_model_and_gaps_are_counted():
    async def scenario():
        async with LightModelServer(TOKEN, port=0) as server:
            url = f"ws://127.0.0.1:{server.port}"
            server.publish(model(0))
            late = LightModelClient(url, TOKEN)
            task = asyncio.create_task(late.run())
            await until(lambda: late.latest is not None)
            assert late.latest.sequence == 0
            server.publish(model(1))
            await until(lambda: late.latest.sequence == 1)
            server.publish(model(5))  # the server skipped 2, 3, 4
            await until(lambda: late.latest.sequence == 5)
            assert late.missed == 3 and late.malformed == 0
            server.publish(model(6)[:-1])  # truncated: counted and skipped, the newest model stays
            server.publish(model(6))
            await until(lambda: late.latest.sequence == 6)
            assert late.malformed == 1 and late.missed == 3
            late.stop()
            await task
    asyncio.run(scenario())


def test_a_slow_client_gets_the_newest_model_and_blocks_no_one():
    async def scenario():
        async with LightModelServer(TOKEN, port=0) as server:
            url = f"ws://127.0.0.1:{server.port}"
            fast = LightModelClient(url, TOKEN)
            task = asyncio.create_task(fast.run())
            slow = await connect(f"{url}?token={TOKEN}", max_size=1 << 20)  # connected, never reads
            await until(lambda: server.clients == 2)
            start = time.perf_counter()
            for sequence in range(200):  # 128 kB messages: the slow client's buffers fill up
                server.publish(model(sequence, vals=4000))  # never blocks, whatever the slow client does
                await asyncio.sleep(0.002)
            assert time.perf_counter() - start < 5.0
            await until(lambda: fast.latest is not None and fast.latest.sequence == 199)
            received = []
            try:
                while True:
                    received.append(await asyncio.wait_for(slow.recv(), 0.5))
            except (asyncio.TimeoutError, TimeoutError):
                pass
            assert received and len(received) < 200  # it skipped ahead ...
            from arlight.dnfi.codec import decode

            assert decode(received[-1]).sequence == 199  # ... and holds the newest model
            await slow.close()
            fast.stop()
            await task
    asyncio.run(scenario())


def test_a_misbehaving_client_is_closed_alone():
    async def scenario():
        async with LightModelServer(TOKEN, port=0) as server:
            url = f"ws://127.0.0.1:{server.port}"
            good = LightModelClient(url, TOKEN)
            task = asyncio.create_task(good.run())
            bad = await connect(f"{url}?token={TOKEN}")
            await until(lambda: server.clients == 2)
            await bad.send(b"\x00" * 10)  # not 'hello'
            with pytest.raises(ConnectionClosed) as closed:
                while True:
                    await asyncio.wait_for(bad.recv(), 2)
            assert closed.value.rcvd.code == 1008
            huge = await connect(f"{url}?token={TOKEN}")
            await huge.send("x" * 10_000)  # over the server's frame limit
            with pytest.raises(ConnectionClosed):
                while True:
                    await asyncio.wait_for(huge.recv(), 2)
            server.publish(model(7))
            await until(lambda: good.latest is not None and good.latest.sequence == 7)
            # the oversized frame may be cut by the parser (1009) or reach the listener (1008) first
            assert server.closed_for_misbehaviour >= 1 and server.clients == 1
            good.stop()
            await task
    asyncio.run(scenario())


def test_clients_reconnect_after_the_server_restarts():
    async def scenario():
        server = LightModelServer(TOKEN, port=0)
        await server.__aenter__()
        port = server.port
        client = LightModelClient(f"ws://127.0.0.1:{port}", TOKEN, backoff=(0.02, 0.2))
        task = asyncio.create_task(client.run())
        server.publish(model(3))
        await until(lambda: client.latest is not None)
        await server.__aexit__(None, None, None)
        await asyncio.sleep(0.3)
        async with LightModelServer(TOKEN, port=port) as restarted:
            restarted.publish(model(0))  # a restarted server counts from 0 again
            await until(lambda: client.latest.sequence == 0)
            assert client.reconnects >= 1
        client.stop()
        await task
    asyncio.run(scenario())


@pytest.mark.slow
def test_benchmark_clients_in_other_processes_receive_every_model():
    """The dnfi-net machinery end to end: a server process, client worker processes, 30 Hz."""
    from arlight.eval.bench_dnfi_net import _measure

    run = _measure(4, 0.5)
    assert run["published"] >= 10 and run["received"] == run["expected_received"]
    assert run["missed"] == 0 and run["stale_at_end"] == 0
    assert 0 < run["p50_ms"] <= run["p99_ms"] < 1000
