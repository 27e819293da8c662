"""``arlight bench dnfi-net``: one server process publishing LightModels at 30 Hz over WebSockets
on loopback to 1, 10, 100 and 1,000 clients; latency from publish to decoded model, bytes per
update, server CPU, stale and missed models; then a fault run (kill and restart the server, drop
half the clients and reconnect them) with the time until every client holds the newest model.

The clients stand for separate devices, so they run in worker processes, one per core (the
server needs about a fifth of one), each with its own event loop; every client decodes every
model.
The server starts publishing once all clients are connected.
"""

from __future__ import annotations

import asyncio
import multiprocessing
import os
import resource
import secrets
import socket
import time
from pathlib import Path

import numpy as np
import uvloop
from rich.table import Table

from arlight.dnfi.codec import encode
from arlight.dnfi.light_model import LightModel
from arlight.eval.machine import machine_info
from arlight.net.client import LightModelClient
from arlight.net.server import LightModelServer

RATE = 30.0
VALS, OBJECTS = 16, 1
CONNECT_TIMEOUT_S = 60.0


def _model(sequence: int, rng: np.random.Generator) -> LightModel:
    return LightModel(rng.normal(size=(VALS, 3)), np.tile([0, -1.0, 0], (VALS, 1)), rng.uniform(size=(VALS, 3)),
                      rng.uniform(size=VALS), rng.normal(size=(OBJECTS, 9, 3)), sequence, time.time())


def _raise_file_limit() -> None:
    """A thousand sockets need more descriptors than the usual soft limit of 1,024."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (hard if hard != resource.RLIM_INFINITY else 65536, hard))


def _serve(port: int, token: str, seconds: float, start_sequence: int, expected: int, report) -> None:
    """Server process: once ``expected`` clients are connected, publish at RATE for ``seconds``;
    report (published, CPU s, wall s)."""
    async def main() -> None:
        rng = np.random.default_rng(start_sequence)
        async with LightModelServer(token, port=port) as server:
            report.put(("ready", 0, 0.0, 0.0))
            waited = time.perf_counter()
            while server.clients < expected and time.perf_counter() - waited < CONNECT_TIMEOUT_S:
                await asyncio.sleep(0.02)
            cpu, wall = time.process_time(), time.perf_counter()
            sequence, next_time = start_sequence, time.perf_counter()
            while time.perf_counter() - wall < seconds:
                server.publish(encode(_model(sequence, rng)))
                sequence += 1
                next_time += 1.0 / RATE
                await asyncio.sleep(max(0.0, next_time - time.perf_counter()))
            report.put(("done", sequence - start_sequence, time.process_time() - cpu, time.perf_counter() - wall))

    _raise_file_limit()
    uvloop.run(main())


def _subscribe(port: int, token: str, count: int, stop, report) -> None:
    """Client worker process: ``count`` clients until ``stop`` is set; reports latencies (ms) of
    the models each received, received and missed counts and every client's newest sequence."""
    async def main() -> None:
        latencies: list[float] = []

        def on_model(model: LightModel, arrived: float) -> None:
            latencies.append((arrived - model.timestamp) * 1e3)

        clients = [LightModelClient(f"ws://127.0.0.1:{port}", token, on_model=on_model) for _ in range(count)]
        tasks = [asyncio.create_task(c.run()) for c in clients]
        while not stop.is_set():
            await asyncio.sleep(0.05)
        for c in clients:
            c.stop()
        await asyncio.gather(*tasks)
        report.put((np.asarray(latencies, np.float32), sum(c.received for c in clients),
                    sum(c.missed for c in clients), [-1 if c.latest is None else c.latest.sequence for c in clients]))

    _raise_file_limit()
    uvloop.run(main())


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start_server(port: int, token: str, seconds: float, start_sequence: int = 0, expected: int = 0):
    context = multiprocessing.get_context("spawn")
    report = context.Queue()
    process = context.Process(target=_serve, args=(port, token, seconds, start_sequence, expected, report), daemon=True)
    process.start()
    assert report.get(timeout=60)[0] == "ready"
    return process, report


def client_workers(count: int) -> int:
    """Worker processes for ``count`` clients: one per core."""
    return max(1, min(count, os.cpu_count() or 1))


def _measure(count: int, seconds: float) -> dict:
    port, token = _free_port(), secrets.token_hex(8)
    process, report = _start_server(port, token, seconds, expected=count)
    context = multiprocessing.get_context("spawn")
    stop, results = context.Event(), context.Queue()
    shares = np.array_split(np.arange(count), client_workers(count))
    workers = [context.Process(target=_subscribe, args=(port, token, len(share), stop, results), daemon=True)
               for share in shares]
    for w in workers:
        w.start()
    _, published, cpu, wall = report.get(timeout=CONNECT_TIMEOUT_S + seconds + 30)
    time.sleep(0.2)  # the last model in flight
    stop.set()
    gathered = [results.get(timeout=60) for _ in workers]
    for w in workers:
        w.join(timeout=10)
    process.join(timeout=5)
    latencies = np.concatenate([g[0] for g in gathered])
    newest = [s for g in gathered for s in g[3]]
    return {"clients": count, "client_workers": len(workers),
            "p50_ms": float(np.percentile(latencies, 50)), "p99_ms": float(np.percentile(latencies, 99)),
            "max_ms": float(latencies.max()), "published": published, "received": sum(g[1] for g in gathered),
            "expected_received": published * count, "missed": sum(g[2] for g in gathered),
            "stale_at_end": sum(1 for s in newest if s < max(newest)), "server_cpu_percent": 100.0 * cpu / wall}


async def _until_all_newest(clients: list[LightModelClient], since: float, timeout: float = 30.0) -> float:
    start = time.perf_counter()
    while time.perf_counter() - start < timeout:
        if all(c.latest is not None and c.latest.timestamp >= since for c in clients):
            return time.perf_counter() - start
        await asyncio.sleep(0.01)
    return float("inf")


async def _fault_run(count: int) -> dict:
    port, token = _free_port(), secrets.token_hex(8)
    process, report = _start_server(port, token, 6.0)
    clients = [LightModelClient(f"ws://127.0.0.1:{port}", token, backoff=(0.05, 0.5)) for _ in range(count)]
    tasks = [asyncio.create_task(c.run()) for c in clients]
    await asyncio.sleep(1.5)
    process.terminate()
    process.join()
    killed = time.time()
    await asyncio.sleep(0.5)
    restarted, _ = _start_server(port, token, 6.0, start_sequence=0)
    restart_s = await _until_all_newest(clients, killed)
    half = count // 2
    for c in clients[:half]:
        c.stop()
    await asyncio.gather(*tasks[:half])
    dropped = time.time()
    fresh = [LightModelClient(f"ws://127.0.0.1:{port}", token) for _ in range(half)]
    tasks = tasks[half:] + [asyncio.create_task(c.run()) for c in fresh]
    clients = clients[half:] + fresh
    rejoin_s = await _until_all_newest(clients, dropped)
    for c in clients:
        c.stop()
    await asyncio.gather(*tasks)
    restarted.terminate()
    restarted.join()
    return {"clients": count, "restart_recovery_s": restart_s, "rejoin_recovery_s": rejoin_s,
            "recovery_s": max(restart_s, rejoin_s)}


def run(out: Path, counts: tuple[int, ...] = (1, 10, 100, 1000), seconds: float = 3.0) -> dict:
    """Run the benchmark; returns the figures (also written to ``out/dnfi-net.json``)."""
    _raise_file_limit()
    runs = [_measure(count, seconds) for count in counts]
    fault = uvloop.run(_fault_run(100))
    size = len(encode(_model(0, np.random.default_rng(0))))
    return {"machine": machine_info(), "backend": machine_info()["backend"], "rate_hz": RATE,
            "bytes_per_update": size, "expected_bytes": 32 + 32 * VALS + 108 * OBJECTS, "runs": runs, "fault": fault}


def table(figures: dict) -> Table:
    t = Table(title=f"dnfi-net ({figures['bytes_per_update']} bytes per update at {figures['rate_hz']:.0f} Hz)")
    for column in ("clients", "p50 ms", "p99 ms", "max ms", "missed", "stale", "server CPU %"):
        t.add_column(column, justify="right")
    for r in figures["runs"]:
        t.add_row(str(r["clients"]), f"{r['p50_ms']:.1f}", f"{r['p99_ms']:.1f}", f"{r['max_ms']:.1f}",
                  str(r["missed"]), str(r["stale_at_end"]), f"{r['server_cpu_percent']:.0f}")
    f = figures["fault"]
    t.add_row(f"fault ({f['clients']})", "", "", "", "", "", f"recovery {f['recovery_s']:.2f} s")
    return t
