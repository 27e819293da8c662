"""The DNFI server end to end on a tiny simulated rig: atlas, split, VALs, SH, the stream."""

import numpy as np
import pytest

from arlight.core.mesh import TriangleMesh
from arlight.dnfi.server.atlas_builder import dilation_weights, rasterise, unwrap
from arlight.dnfi.server.extraction import extract, read_stream
from arlight.dnfi.server.pipeline import ServerSettings
from arlight.dnfi.server.recording import read_rig
from arlight.dnfi.server.vals import ValSettings
from arlight.eval.bench_dnfi_server import path_traced_irradiance
from arlight.world.fisheye_rig import simulate_fisheye_rig
from arlight.world.renderer import RealityRenderer, RenderSettings
from test_world_renderer import corner_form_factor
from world_fixtures import BASE, box_room

LIGHT = {"name": "light", "kind": "area", "center": (1.5, 2.49, 1.5), "size": (0.5, 0.5), "normal": (0, -1, 0),
         "radiance": 20.0}


def test_rasterised_atlas_covers_the_mesh_area():
    quad = TriangleMesh(np.array([[0, 0, 0], [2, 0, 0], [2, 0, 1], [0, 0, 1]], np.float32),
                        np.array([[0, 2, 1], [0, 3, 2]], np.int32))
    atlas = rasterise(unwrap(quad), 64)
    np.testing.assert_allclose(atlas.area.sum(), 2.0, rtol=0.02)
    assert np.allclose(atlas.normal, [0, 1, 0], atol=1e-6)
    inside = atlas.position
    assert inside[:, 0].min() >= -1e-6 and inside[:, 0].max() <= 2 + 1e-6 and np.allclose(inside[:, 1], 0)


def dilate(values, known, texels=2):
    """Brute-force reference: every unknown texel with known 8-neighbours takes their mean, ``texels`` times."""
    values, known = values.copy(), known.copy()
    for _ in range(texels):
        grown = values.copy()
        grow = np.zeros_like(known)
        for y, x in zip(*np.nonzero(~known)):
            window = (slice(max(y - 1, 0), y + 2), slice(max(x - 1, 0), x + 2))
            if known[window].any():
                grown[y, x] = values[window][known[window]].mean(axis=0)
                grow[y, x] = True
        values, known = grown, known | grow
    return values


def test_dilation_pads_two_texels_only():
    values = np.zeros((9, 9, 3), np.float32)
    known = np.zeros((9, 9), bool)
    values[4, 4], known[4, 4] = 5.0, True
    padded = dilate(values, known, texels=2)
    assert (padded[2:7, 2:7] == 5.0).all() and (padded[:2] == 0).all() and (padded[:, 7:] == 0).all()


def test_dilation_weights_equal_dilating_the_whole_atlas(rng):
    known = rng.random((24, 24)) < 0.15
    values = rng.random((24, 24, 3)) * known[..., None]
    texels = rng.choice(24 * 24, 200, replace=False)
    operator = dilation_weights(known, texels)
    np.testing.assert_allclose(operator @ values.reshape(-1, 3), dilate(values, known).reshape(-1, 3)[texels],
                               atol=1e-12)
    assert set(np.unique(operator.indices)) <= set(np.flatnonzero(known))  # only known texels are read


@pytest.fixture
def tiny_rig(tmp_path, monkeypatch):
    monkeypatch.setenv("ARLIGHT_CACHE", str(tmp_path / "cache"))
    scene = box_room(emitters=[LIGHT], virtual=[{"name": "blob", "mesh": "builtin:object", "material": "white",
                                                 "position": (1.5, 0.0, 1.5), "scale": 0.3}])
    simulate_fisheye_rig(scene, BASE, tmp_path / "rig", frames=2, resolution=96, render=RenderSettings(spp=8))
    return scene, read_rig(tmp_path / "rig")


def test_server_finds_the_light_and_writes_a_stream(tiny_rig, tmp_path):
    scene, recording = tiny_rig
    assert len(recording.cameras) == 4 and recording.object_centres.shape == (1, 3)
    # tau 0.3: the panel alone is direct light (at 0.9 the bright ceiling around it joins its cluster)
    models, server = extract(recording, tmp_path / "out", ServerSettings(atlas=96, tau=0.3, vals=ValSettings(clusters=4)))
    model = models[-1]
    brightest = np.argmax(model.intensity.sum(1))
    np.testing.assert_allclose(model.positions[brightest], [1.5, 2.49, 1.5], atol=0.15)
    np.testing.assert_allclose(model.normals[brightest], [0, -1, 0], atol=0.05)
    light_intensity = 20.0 * 0.25  # L * A of the panel, W/sr per channel
    near = np.linalg.norm(model.positions - [1.5, 2.49, 1.5], axis=1) < 0.4  # k-means may split the panel
    assert 0.6 * light_intensity < model.intensity[near].sum(0).mean() < 1.6 * light_intensity
    assert model.sh.shape == (1, 9, 3) and model.sh[0, 0].mean() > 0  # indirect light around the object
    stream = list(read_stream(tmp_path / "out" / "models.arlm"))
    assert [m.sequence for m in stream] == [0, 1]
    np.testing.assert_array_equal(stream[1].positions, model.positions)
    assert {"project_into_atlas", "kmeans", "sh_projection"} <= set(server.timer.steps)


def test_path_traced_irradiance_matches_the_form_factor(monkeypatch):
    monkeypatch.setenv("ARLIGHT_CACHE", "off")
    scene = box_room(emitters=[{**LIGHT, "center": (1.5, 1.0, 1.5)}])
    scene = scene.model_copy(update={"shapes": [s for s in scene.shapes if s.name == "floor"]})
    e = path_traced_irradiance(RealityRenderer(scene, BASE, use_cache=False), np.array([[1.5, 0.0, 1.5]]),
                               np.array([[0, 1.0, 0]]), samples=1 << 16)
    expected = np.pi * 20.0 * 4 * corner_form_factor(0.25, 0.25, 1.0)  # E = pi L F
    np.testing.assert_allclose(e[0], expected, rtol=0.03)


def test_objects_pass_light_to_each_other(tmp_path, monkeypatch):
    """Object 1 shows up in object 0's SH as a diffuse surface lit by its total light of the last
    update: against Monte Carlo rays from object 0's centre to object 1's mesh, projected to SH."""
    from arlight.core import sh
    from arlight.core.backend import mitsuba
    from arlight.core.sampling import sample_uniform_sphere
    from arlight.dnfi.server.pipeline import LightServer

    monkeypatch.setenv("ARLIGHT_CACHE", str(tmp_path / "cache"))
    blobs = [{"name": f"blob{k}", "mesh": "builtin:object", "material": "white", "position": (x, 0.0, 1.5),
              "scale": 0.4} for k, x in enumerate((1.2, 1.8))]
    scene = box_room(emitters=[LIGHT], virtual=blobs)
    simulate_fisheye_rig(scene, BASE, tmp_path / "rig", frames=1, resolution=96, render=RenderSettings(spp=8))
    recording = read_rig(tmp_path / "rig")
    assert len(recording.objects) == 2
    server = LightServer.for_recording(recording, ServerSettings(atlas=96, tau=0.3, vals=ValSettings(clusters=4)))
    first, _ = server.update(recording.images(0))  # the others are still dark: no total light yet
    lit_by = server.lookups.total[1].copy()
    second, _ = server.update(recording.images(0))  # the same frames: only the reflections differ
    reflected = second.sh[0].astype(np.float64) - first.sh[0]

    mi = mitsuba()
    other = mi.load_dict({"type": "scene", "object": recording.objects[1].mesh.to_mitsuba("blob1")})
    directions = sample_uniform_sphere(np.random.default_rng(0).random((400_000, 2)))
    origin = np.broadcast_to(recording.object_centres[0], directions.shape).astype(np.float32)
    si = other.ray_intersect(mi.Ray3f(mi.Point3f(*origin.T), mi.Vector3f(*directions.astype(np.float32).T)))
    hit = np.asarray(si.is_valid())
    normal = np.asarray(si.n).T[hit]
    normal *= -np.sign(np.sum(normal * directions[hit], axis=1, keepdims=True))
    radiance = 0.5 / np.pi * sh.evaluate(sh.irradiance_from_radiance(lit_by), normal)
    expected = 4 * np.pi / len(directions) * sh.basis(directions[hit]).T @ radiance  # Monte Carlo SH projection
    assert hit.mean() > 0.02 and expected[0].min() > 0
    np.testing.assert_allclose(reflected[0], expected[0], rtol=0.1)  # the DC term: the reflected light's amount
    assert np.dot(reflected[1:4, 0], expected[1:4, 0]) > 0.9 * np.linalg.norm(reflected[1:4, 0]) * np.linalg.norm(
        expected[1:4, 0])  # and it comes from object 1's side


def test_a_cameras_calibration_corrects_its_frames(tiny_rig, tmp_path):
    import json

    from arlight.dnfi.server.calibration import Calibration
    from arlight.dnfi.server.recording import RecordingError

    _, recording = tiny_rig
    matrix = np.array([[0.9, 0.1, 0.0], [0.05, 1.1, -0.05], [0.0, -0.1, 1.2]])
    (recording.root / "cam1.json").write_text(json.dumps(Calibration(np.tile(np.linspace(0, 1, 256)[:, None], 3),
                                                                      matrix, 0.01).to_json()))
    index = json.loads((recording.root / "rig.json").read_text())
    index["cameras"][1]["calibration"] = "cam1.json"
    (recording.root / "rig.json").write_text(json.dumps(index))
    calibrated = read_rig(recording.root)
    raw, corrected = recording.images(0), calibrated.images(0)
    np.testing.assert_allclose(corrected[1], raw[1] @ matrix.T, rtol=1e-5, atol=1e-7)
    np.testing.assert_array_equal(corrected[0], raw[0])  # cameras without a calibration are left alone
    (recording.root / "cam1.json").write_text('{"response": [1, 2], "colour_matrix": "x"}')
    with pytest.raises(RecordingError, match="cam1.json"):
        read_rig(recording.root)


def test_a_camera_without_a_new_frame_keeps_its_last(tiny_rig):
    from arlight.dnfi.server.pipeline import LightServer

    _, recording = tiny_rig
    settings = ServerSettings(atlas=96, tau=0.3, smoothing=1.0, vals=ValSettings(clusters=4))
    first, second = recording.images(0), recording.images(1)
    server = LightServer.for_recording(recording, settings)
    server.update(first)
    _, partial = server.update([second[0], None, None, None])  # only camera 0 has a new frame
    reference = LightServer.for_recording(recording, settings)
    _, mixed = reference.update([second[0], *first[1:]])
    np.testing.assert_array_equal(partial.atlas.radiance, mixed.atlas.radiance)
    assert not np.array_equal(partial.atlas.radiance, server.update(second)[1].atlas.radiance)
    with pytest.raises(ValueError, match="camera 1"):
        LightServer.for_recording(recording, settings).update([second[0], None, None, None])
