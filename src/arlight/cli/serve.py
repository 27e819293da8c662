"""``arlight serve`` and ``arlight client``: the light model over WebSockets."""

from __future__ import annotations

import asyncio
import os
import secrets
import struct
import time
from pathlib import Path

import numpy as np
import typer
import uvloop
from rich.console import Console

from arlight.cli.options import vector3
from arlight.cli.rig_source import rig_from_source
from arlight.core.colour import linear_to_srgb
from arlight.core.image_io import write_image
from arlight.core.pose import look_at
from arlight.dnfi.client.preview import ObjectPreview
from arlight.dnfi.codec import encode
from arlight.dnfi.server.pipeline import LightServer, ServerSettings
from arlight.dnfi.server.recording import RecordingError
from arlight.net.client import LightModelClient
from arlight.net.server import LightModelServer
from arlight.world.mitsuba_scene import load_scene_mesh
from arlight.world.mobile_capture import pinhole_for
from arlight.world.scene import SceneError


def serve(
    source: str = typer.Argument(..., help="A scene (cornell, office, a TOML file) or a rig folder with rig.json."),
    host: str = typer.Option("127.0.0.1", help="Address to bind (localhost unless told otherwise)."),
    port: int = typer.Option(8765, help="TCP port."),
    token: str = typer.Option("", help="Token clients must present (default: $ARLIGHT_TOKEN or a new random one)."),
    atlas: int = typer.Option(512, help="Atlas texels per side."),
    frames: int = typer.Option(4, min=1, help="Time steps to simulate for a scene (the server cycles through them)."),
    duration: float = typer.Option(0.0, help="Stop after this many seconds (0: run until interrupted)."),
    work: Path = typer.Option(Path("out/serve"), help="Folder for the simulated rig."),
) -> None:
    """Run the server pipeline continuously and publish every new LightModel."""
    console = Console()
    token = token or os.environ.get("ARLIGHT_TOKEN") or secrets.token_urlsafe(16)
    try:
        recording = rig_from_source(console, source, work, frames, 256, 16)
    except (SceneError, RecordingError) as error:
        console.print(f"[red]error:[/red] {error}")
        raise typer.Exit(1) from error
    server_pipeline = LightServer.for_recording(recording, ServerSettings(atlas=atlas))

    async def main() -> None:
        async with LightModelServer(token, host, port) as server:
            console.print(f"serving ws://{host}:{server.port} (token {token})")
            start, index = time.perf_counter(), 0
            while duration <= 0 or time.perf_counter() - start < duration:
                images = recording.images(index % len(recording.frames))
                index += 1
                if server_pipeline.missing_cameras(images):
                    continue  # a camera has not delivered a usable frame yet (logged by the recording)
                model, _ = await asyncio.to_thread(server_pipeline.update, images, time.time())
                server.publish(encode(model))

    try:
        uvloop.run(main())
    except KeyboardInterrupt:
        console.print("stopped")


def client(
    server: str = typer.Option("ws://127.0.0.1:8765", "--server", help="Server URL."),
    token: str = typer.Option("", help="Token (default: $ARLIGHT_TOKEN)."),
    out: Path = typer.Option(..., "--out", help="Folder for the received models and the rendered frames."),
    count: int = typer.Option(10, min=1, help="Models to receive before stopping."),
    object: str = typer.Option("builtin:object", "--object", help="Mesh of the virtual object the user places."),
    at: str = typer.Option("1.55,0,1.35", "--at", help="X,Y,Z of the object's bottom centre, metres."),
    scale: float = typer.Option(0.4, "--scale", help="Scale of the mesh."),
    timeout: float = typer.Option(30.0, help="Give up after this many seconds."),
) -> None:
    """Subscribe to a server and render this client's own view of the object for every model."""
    console = Console()
    token = token or os.environ.get("ARLIGHT_TOKEN", "")
    mesh = load_scene_mesh(object, Path(".")).placed(vector3(at), scale)
    preview = ObjectPreview(mesh)
    camera = pinhole_for(320, 240, 50.0)
    out.mkdir(parents=True, exist_ok=True)
    received: list = []

    def on_model(model, arrived: float) -> None:
        received.append(model)

    async def main() -> LightModelClient:
        subscriber = LightModelClient(server, token, on_model=on_model)
        task = asyncio.create_task(subscriber.run())
        start = time.perf_counter()
        while len(received) < count and not subscriber.refused and time.perf_counter() - start < timeout:
            await asyncio.sleep(0.05)
        subscriber.stop()
        await task
        return subscriber

    subscriber = uvloop.run(main())
    if subscriber.refused:
        console.print("[red]error:[/red] the server refused the token")
        raise typer.Exit(1)
    centre = mesh.centre
    with open(out / "models.arlm", "wb") as stream:
        for i, model in enumerate(received):
            message = encode(model)
            stream.write(struct.pack("<I", len(message)) + message)
            angle = 2 * np.pi * i / max(len(received), 1)  # this client's own camera path
            eye = centre + [1.2 * np.cos(angle), 0.5, 1.2 * np.sin(angle)]
            image, _ = preview.render(model, camera, look_at(eye, centre))
            write_image(out / f"{i:06d}.png", linear_to_srgb(np.clip(image, 0, 1)))
    console.print(f"received {subscriber.received} models (missed {subscriber.missed}, malformed "
                  f"{subscriber.malformed}, reconnects {subscriber.reconnects}); wrote {len(received)} frames to {out}")
