"""The benchmarks ``arlight bench NAME`` runs, by name: each module has ``run(out) -> figures``
(a JSON-serialisable dict with ``machine`` and ``backend``) and ``table(figures) -> rich Table``."""

from __future__ import annotations

from arlight.eval import (
    bench_dnfi_client,
    bench_dnfi_net,
    bench_dnfi_server,
    bench_nei_capture,
    bench_nei_real,
    bench_nei_render,
)

BENCHES = {"nei-capture": bench_nei_capture, "nei-render": bench_nei_render, "nei-real": bench_nei_real,
           "dnfi-server": bench_dnfi_server, "dnfi-client": bench_dnfi_client, "dnfi-net": bench_dnfi_net}
