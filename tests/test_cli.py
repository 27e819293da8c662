import json

import av
import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from arlight.capture.arlight_format import write_arlight
from arlight.cli.main import app
from arlight.cli.options import index_ranges, indices
from arlight.core import backend
from capture_fixtures import synthetic_frames
from conftest import require_scene_data, require_shared

runner = CliRunner(env={"COLUMNS": "200"})


def test_info_names_the_backend():
    result = runner.invoke(app, ["info"])
    assert result.exit_code == 0, result.output
    assert backend.variant() in result.output


def test_capture_info_on_the_real_7scenes_frames():
    result = runner.invoke(app, ["capture-info", str(require_shared("7scenes-redkitchen-every10"))])
    assert result.exit_code == 0, result.output
    assert "100 listed, 100 readable" in result.output and "640x480" in result.output


def test_capture_info_reports_skipped_frames_and_fails_without_usable_ones(tmp_path):
    root = tmp_path / "cap"
    write_arlight(root, synthetic_frames(3))
    (root / "colour" / "000001.png").write_bytes(b"")
    result = runner.invoke(app, ["capture-info", str(root)])
    assert result.exit_code == 0 and "skipped 1 of 3 frames" in result.output
    for png in (root / "colour").glob("*.png"):
        png.write_bytes(b"")
    result = runner.invoke(app, ["capture-info", str(root)])
    assert result.exit_code == 1 and "none of the 3 frames" in result.output


@pytest.mark.slow
def test_demo_runs_the_whole_pipeline(tmp_path, monkeypatch):
    require_scene_data("office")
    monkeypatch.setenv("ARLIGHT_CACHE", str(tmp_path / "cache"))
    result = runner.invoke(app, ["demo", "--out", str(tmp_path), "--resolution", "64x36", "--spp", "4",
                                 "--scan-frames", "6", "--orbit-frames", "2", "--quality", "low"])
    assert result.exit_code == 0, result.output
    for name in ("side_by_side.png", "difference.png", "reflectance.png", "augmented/augmented.mp4",
                 "augmented/frames/000006.png", "augmented/difference/000007.exr", "reconstruction/points.ply"):
        assert (tmp_path / name).is_file(), name
    report = (tmp_path / "report.md").read_text()
    assert "relative RMSE" in report and "render_object" in report


def test_simulate_and_groundtruth_commands(tmp_path, monkeypatch):
    monkeypatch.setenv("ARLIGHT_CACHE", str(tmp_path / "cache"))
    capture = tmp_path / "cap"
    result = runner.invoke(app, ["simulate", "cornell", "--out", str(capture), "--frames", "2", "--resolution",
                                 "32x24", "--spp", "2", "--depth", "sparse"])
    assert result.exit_code == 0, result.output
    info = runner.invoke(app, ["capture-info", str(capture)])
    assert "2 listed, 2 readable" in info.output and "32x24" in info.output
    result = runner.invoke(app, ["groundtruth", str(capture), "--object", "builtin:object", "--at", "1.5,0,1.4",
                                 "--scale", "0.4", "--frames", "1", "--out", str(tmp_path / "gt"), "--spp", "4"])
    assert result.exit_code == 0, result.output
    for name in ("without.exr", "with.exr", "delta.exr", "mask.png", "augmented.png", "report.json"):
        assert (tmp_path / "gt" / "000001" / name).is_file()
    result = runner.invoke(app, ["groundtruth", str(capture), "--object", "builtin:object", "--at", "1,0,1",
                                 "--frames", "7", "--out", str(tmp_path / "gt")])
    assert result.exit_code == 1 and "has 2 frames" in result.output


def test_simulate_fisheye_rig_command(tmp_path, monkeypatch):
    monkeypatch.setenv("ARLIGHT_CACHE", str(tmp_path / "cache"))
    result = runner.invoke(app, ["simulate", "cornell", "--device", "fisheye", "--out", str(tmp_path / "rig"),
                                 "--frames", "2", "--resolution", "32x32", "--spp", "2", "--dynamic", "move"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "rig" / "cam3" / "000001.exr").is_file() and (tmp_path / "rig" / "rig.json").is_file()
    bad = runner.invoke(app, ["simulate", "nowhere", "--out", str(tmp_path / "x")])
    assert bad.exit_code == 1 and "no built-in scene" in bad.output


def test_capture_command_on_a_simulated_capture(tmp_path, monkeypatch):
    require_scene_data("office")
    monkeypatch.setenv("ARLIGHT_CACHE", str(tmp_path / "cache"))
    capture = tmp_path / "cap"
    assert runner.invoke(app, ["simulate", "office", "--out", str(capture), "--frames", "3", "--resolution",
                               "64x48", "--spp", "2"]).exit_code == 0
    recon = tmp_path / "recon"
    result = runner.invoke(app, ["capture", str(capture), "--out", str(recon), "--gbuffer", "64x36", "--corrected"])
    assert result.exit_code == 0, result.output

    from arlight.core.pointcloud_io import read_ply

    compensation = json.loads((recon / "compensation.json").read_text())
    assert [f["status"] for f in compensation["frames"]][0] == "ok" and len(compensation["frames"]) == 3
    assert compensation["frames"][0]["C"] == [[1, 0, 0], [0, 1, 0], [0, 0, 1]]  # C_0 = I
    cloud = read_ply(recon / "points.ply")
    assert len(cloud) > 100 and np.allclose(np.linalg.norm(cloud.normals, axis=1), 1, atol=1e-3)
    summary = json.loads((recon / "reconstruction.json").read_text())
    assert summary["points"] == len(cloud) and summary["clipped_points"] == int(cloud.clipped.sum())
    assert summary["clipped_radiance_share"] == cloud.clipped_share()
    timing = json.loads((recon / "timing.json").read_text())
    assert {"update_ct", "gbuffer_splat", "normal_estimation"} <= set(timing["steps_ms"])
    assert (recon / "corrected" / "000002.exr").is_file()
    out = tmp_path / "aug"
    result = runner.invoke(app, ["augment", str(recon), "--object", "builtin:object", "--at", "2.4,0.76,1.7",
                                 "--scale", "0.3", "--quality", "low", "--frames", "1-2", "--out", str(out)])
    assert result.exit_code == 0, result.output
    for name in ("frames/000001.png", "frames/000002.png", "difference/000002.exr", "difference/000002.png",
                 "augmented.mp4", "timing.json"):
        assert (out / name).is_file(), name
    augment_timing = json.loads((out / "timing.json").read_text())
    assert augment_timing["frames"] == 2 and augment_timing["steps_ms"]["render_object"] > 0
    with av.open(str(out / "augmented.mp4")) as video:  # H.264, which browsers play
        assert video.streams.video[0].codec_context.name == "h264" and video.streams.video[0].frames == 2
    recovered = augment_timing["settings"]["recovered_lights"]
    assert {"lights", "fit_points", "patches"} <= set(recovered)
    gloss = augment_timing["settings"]["surface_gloss"]
    assert 0 <= gloss["frames"] <= 3 and 0 <= gloss["glossy_cells"] <= gloss["cells"]
    assert (recon / "surface_gloss.npz").is_file()  # kept with the reconstruction
    # an object far outside the room changes nothing: composition and C_t^-1 give the frame back (at
    # 50 m, the sparse capture's holes let a candidate or two see it)
    far = tmp_path / "far"
    result = runner.invoke(app, ["augment", str(recon), "--object", "builtin:object", "--at", "1000,1000,1000",
                                 "--quality", "low", "--frames", "2,5-6", "--keep-clipped-lights", "--matte-surfaces",
                                 "--out", str(far)])
    assert result.exit_code == 0, result.output
    assert "2 of the 3 frames asked for are not in" in " ".join(result.output.split())
    far_timing = json.loads((far / "timing.json").read_text())
    assert far_timing["frames"] == 1 and far_timing["settings"]["frames_not_in_capture"] == [5, 6]
    assert far_timing["settings"]["recovered_lights"]["lights"] == []  # kept as captured
    assert far_timing["settings"]["surface_gloss"] is None  # all Lambertian
    from arlight.capture import open_capture
    from arlight.core.colour import gamma_to_linear, linear_to_gamma
    from arlight.core.image_io import read_image

    frame = open_capture(capture)[2]  # averaged to G-buffer size in linear light, as the pipeline does
    original = linear_to_gamma(cv2.resize(gamma_to_linear(frame.colour_ldr), (64, 36), interpolation=cv2.INTER_AREA))
    assert np.abs(read_image(far / "frames" / "000002.png") - original).max() < 1.5 / 255
    bad = runner.invoke(app, ["augment", str(recon), "--at", "0,0,0", "--frames", "7", "--out", str(out)])
    assert bad.exit_code == 1 and "none of the frames" in bad.output
    bad = runner.invoke(app, ["augment", str(tmp_path), "--at", "0,0,0", "--out", str(out)])
    assert bad.exit_code == 1 and "reconstruction.json: missing" in bad.output
    bad = runner.invoke(app, ["augment", str(recon), "--at", "0,0,0", "--method", "nope", "--out", str(out)])
    assert bad.exit_code != 0 and "nope" in bad.output


def test_dnfi_extract_command(tmp_path, monkeypatch):
    require_scene_data("cornell")
    monkeypatch.setenv("ARLIGHT_CACHE", str(tmp_path / "cache"))
    result = runner.invoke(app, ["dnfi", "extract", "cornell", "--out", str(tmp_path / "dnfi"), "--frames", "2",
                                 "--resolution", "32", "--spp", "2", "--atlas", "64", "--vals", "4"])
    assert result.exit_code == 0, result.output
    from arlight.dnfi.server.extraction import read_stream

    models = list(read_stream(tmp_path / "dnfi" / "models.arlm"))
    assert len(models) == 2 and models[0].count <= 4 and models[0].sh.shape == (1, 9, 3)
    rendered = tmp_path / "client"
    result = runner.invoke(app, ["dnfi", "render", str(tmp_path / "dnfi" / "models.arlm"), "--scene", "cornell",
                                 "--resolution", "64x36", "--frames", "2", "--tile", "8", "--out", str(rendered)])
    assert result.exit_code == 0, result.output
    assert (rendered / "frames" / "000001.png").is_file() and (rendered / "frames" / "000000.exr").is_file()

    timing = json.loads((rendered / "timing.json").read_text())
    assert timing["frames"][0]["coverage"] < timing["frames"][1]["coverage"]  # the camera approaches
    bad = runner.invoke(app, ["dnfi", "render", str(tmp_path / "dnfi" / "models.arlm"), "--culling", "nope",
                              "--out", str(rendered)])
    assert bad.exit_code != 0 and "nope" in bad.output
    bad = runner.invoke(app, ["dnfi", "extract", str(tmp_path), "--out", str(tmp_path / "x")])
    assert bad.exit_code == 1 and "not a TOML scene file" in bad.output


@pytest.mark.slow
def test_serve_and_client_commands(tmp_path, monkeypatch):
    import socket
    import subprocess
    import sys

    from arlight.world.fisheye_rig import simulate_fisheye_rig
    from arlight.world.renderer import RenderSettings
    from world_fixtures import BASE, box_room

    monkeypatch.setenv("ARLIGHT_CACHE", str(tmp_path / "cache"))
    scene = box_room(emitters=[{"name": "light", "kind": "area", "center": (1.5, 2.49, 1.5), "size": (0.5, 0.5),
                                "normal": (0, -1, 0), "radiance": 20.0}],
                     virtual=[{"name": "blob", "mesh": "builtin:object", "material": "white",
                               "position": (1.5, 0.0, 1.5), "scale": 0.3}])
    simulate_fisheye_rig(scene, BASE, tmp_path / "rig", frames=1, resolution=32, render=RenderSettings(spp=2))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = subprocess.Popen([sys.executable, "-m", "arlight.cli.main", "serve", str(tmp_path / "rig"), "--port",
                               str(port), "--token", "t0k", "--atlas", "64", "--duration", "20"],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        result = runner.invoke(app, ["client", "--server", f"ws://127.0.0.1:{port}", "--token", "t0k", "--out",
                                     str(tmp_path / "client"), "--count", "2", "--at", "1.5,0,1.5", "--timeout", "60"])
        assert result.exit_code == 0, result.output
        assert (tmp_path / "client" / "000001.png").is_file() and "received" in result.output
        refused = runner.invoke(app, ["client", "--server", f"ws://127.0.0.1:{port}", "--token", "nope", "--out",
                                      str(tmp_path / "x"), "--count", "1", "--timeout", "20"])
        assert refused.exit_code == 1 and "refused" in refused.output
    finally:
        server.terminate()
        server.wait(timeout=10)


def test_index_ranges_give_back_the_frame_numbers_they_were_made_from():
    rng = np.random.default_rng(4)
    for _ in range(50):
        numbers = sorted(set(rng.integers(0, 40, rng.integers(1, 30)).tolist()))
        text = index_ranges(numbers)
        assert indices(text) == numbers
        assert len(text.split(",")) == 1 + int(np.sum(np.diff(numbers) > 1))  # one entry per run


def test_bad_inputs_end_in_one_line_naming_the_file(tmp_path):
    """A nerfstudio frame that is not an object, and an output folder that cannot be written, are
    clear errors before any work, not tracebacks."""
    dataset = tmp_path / "ns"
    dataset.mkdir()
    (dataset / "transforms.json").write_text(json.dumps({"fl_x": 50, "cx": 32, "cy": 24, "w": 64, "h": 48,
                                                         "frames": [1]}))
    result = runner.invoke(app, ["capture", str(dataset), "--out", str(tmp_path / "recon")])
    assert result.exit_code == 1 and "frames[0] is int 1" in result.output and result.exception.__class__ is SystemExit
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    for command in (["capture", str(dataset)], ["augment", str(dataset), "--at", "0,0,0"],
                    ["dnfi", "extract", "cornell"]):
        result = runner.invoke(app, [*command, "--out", str(blocker / "sub")])
        assert result.exit_code == 2 and "cannot write there" in result.output, (command, result.output)
        assert isinstance(result.exception, SystemExit)


def test_a_capture_without_depth_is_warned_about_and_refused_by_augment(tmp_path):
    """Frames without depth give no environment samples: `capture` says so, `augment` refuses."""
    from arlight.core.image_io import write_image

    (tmp_path / "images").mkdir()
    frames = []
    for i in range(2):
        write_image(tmp_path / "images" / f"{i}.png", np.full((24, 32, 3), 0.5, np.float32))
        pose = np.eye(4)
        pose[0, 3] = 0.1 * i
        frames.append({"file_path": f"images/{i}.png", "transform_matrix": pose.tolist()})
    (tmp_path / "transforms.json").write_text(json.dumps({"fl_x": 30, "cx": 15.5, "cy": 11.5, "w": 32, "h": 24,
                                                          "frames": frames}))
    recon = tmp_path / "recon"
    result = runner.invoke(app, ["capture", str(tmp_path), "--out", str(recon)], env={"COLUMNS": "200"})
    assert result.exit_code == 0 and "only 0 environment samples (0 of 2 frames had depth)" in result.output
    result = runner.invoke(app, ["augment", str(recon), "--at", "0,0,0", "--out", str(tmp_path / "aug")])
    assert result.exit_code == 1 and "holds no environment samples" in result.output


def test_dnfi_extract_skips_and_names_unusable_frames(tmp_path, monkeypatch):
    """A rig whose frames are corrupt, missing or of the wrong size: each is skipped with its file
    named, the cameras' last good frames stand, and a time step before every camera has a good
    frame is left out."""
    require_scene_data("cornell")
    monkeypatch.setenv("ARLIGHT_CACHE", str(tmp_path / "cache"))
    first = tmp_path / "first"
    assert runner.invoke(app, ["dnfi", "extract", "cornell", "--out", str(first), "--frames", "3", "--resolution", "32",
                               "--spp", "2", "--atlas", "64", "--vals", "4"]).exit_code == 0
    rig = next(first.rglob("rig.json")).parent
    index = json.loads((rig / "rig.json").read_text())
    frames = [[rig / image for image in frame["images"]] for frame in index["frames"]]
    frames[1][0].unlink()  # camera 0's frame 0 stands in for it
    from arlight.core.image_io import write_image

    write_image(frames[2][1], np.zeros((8, 8, 3), np.float32))  # the wrong size: camera 1's frame 0 stands
    out = tmp_path / "again"
    result = runner.invoke(app, ["dnfi", "extract", str(rig), "--out", str(out)], env={"COLUMNS": "250"})
    assert result.exit_code == 0, result.output
    from arlight.dnfi.server.extraction import read_stream

    assert len(list(read_stream(out / "models.arlm"))) == 3
    reasons = " ".join(s["reason"] for s in json.loads((out / "timing.json").read_text())["skipped_frames"])
    assert str(frames[1][0]) in reasons and "8x8" in reasons and "2 frames skipped" in result.output
    frames[0][1].write_bytes(b"not an exr")  # now camera 1 never has a usable frame before the others fail
    result = runner.invoke(app, ["dnfi", "extract", str(rig), "--out", str(tmp_path / "third")],
                           env={"COLUMNS": "250"})
    assert result.exit_code == 1 and "no time step had a usable frame from every camera" in result.output
    assert str(frames[0][1]) in result.output and isinstance(result.exception, SystemExit)
