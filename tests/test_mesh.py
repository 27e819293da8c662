import numpy as np
import pytest
import trimesh

from arlight.core.backend import mitsuba
from arlight.core.mesh import MeshError, TriangleMesh, load_mesh
from conftest import require_shared


def unit_box() -> TriangleMesh:
    return TriangleMesh.from_trimesh(trimesh.creation.box(extents=(1.0, 1.0, 1.0)))


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".glb", ".stl"])
def test_formats_round_trip_through_trimesh(tmp_path, suffix):
    source = trimesh.creation.icosphere(subdivisions=2, radius=0.3)
    source.apply_translation([1.0, 2.0, 3.0])
    path = tmp_path / f"sphere{suffix}"
    source.export(path)
    mesh = load_mesh(path)
    np.testing.assert_allclose(mesh.bounds, source.bounds, atol=1e-5)
    assert len(mesh.faces) == len(source.faces)
    assert mesh.is_watertight()


def test_glb_scene_transforms_are_applied(tmp_path):
    scene = trimesh.Scene()
    matrix = trimesh.transformations.translation_matrix([5.0, 0.0, 0.0])
    scene.add_geometry(trimesh.creation.box(extents=(1, 1, 1)), transform=matrix)
    scene.export(tmp_path / "scene.glb")
    np.testing.assert_allclose(load_mesh(tmp_path / "scene.glb").centre, [5, 0, 0], atol=1e-6)


def test_bad_files_name_the_file(tmp_path):
    with pytest.raises(MeshError, match="missing.obj"):
        load_mesh(tmp_path / "missing.obj")
    garbage = tmp_path / "garbage.ply"
    garbage.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\nend_header\n1 2\n")
    with pytest.raises(MeshError, match="garbage.ply"):
        load_mesh(garbage)


def test_transform_and_placement():
    box = unit_box()
    moved = box.transformed(np.diag([2.0, 1.0, 1.0, 1.0]))
    np.testing.assert_allclose(moved.bounds, [[-1, -0.5, -0.5], [1, 0.5, 0.5]], atol=1e-6)
    mirrored = box.transformed(np.diag([-1.0, 1.0, 1.0, 1.0]))
    assert mirrored.to_trimesh().volume > 0  # winding flipped with the handedness
    placed = box.placed(position=(0.0, 0.0, 2.0), scale=0.5, rotate_y_deg=90.0)
    np.testing.assert_allclose(placed.bounds, [[-0.25, 0.0, 1.75], [0.25, 0.5, 2.25]], atol=1e-6)


def test_mitsuba_ray_cast_hits_at_the_analytic_distance():
    mi = mitsuba()
    scene = mi.load_dict({"type": "scene", "box": unit_box().to_mitsuba("box")})
    origins = np.array([[0.0, 0.0, -3.0], [0.2, 0.1, -3.0], [0.0, 2.0, -3.0]])
    rays = mi.Ray3f(mi.Point3f(origins.T), mi.Vector3f(np.tile([[0.0], [0.0], [1.0]], (1, 3))))
    hits = scene.ray_intersect(rays)
    np.testing.assert_allclose(np.asarray(hits.t)[:2], [2.5, 2.5], atol=1e-5)
    assert list(np.asarray(hits.is_valid())) == [True, True, False]


def test_stanford_bunny_loads():
    mesh = load_mesh(require_shared("meshes/bun_zipper_res4.ply"))
    assert len(mesh.faces) > 900 and mesh.normals is not None
    assert np.all(np.ptp(mesh.bounds, axis=0) < 0.2)  # the scan is in metres, about 15 cm across


def test_placement_turns_the_object_up_to_a_given_direction():
    from arlight.core.mesh import rotation_between

    tall = TriangleMesh.from_trimesh(trimesh.creation.box(extents=(0.2, 1.0, 0.2)))
    hanging = tall.placed((0.0, 0.0, 0.0), up=(0.0, -1.0, 0.0))  # a y-down world, as 7-Scenes'
    np.testing.assert_allclose(hanging.bounds, [[-0.1, -1.0, -0.1], [0.1, 0.0, 0.1]], atol=1e-6)
    rng = np.random.default_rng(0)
    for _ in range(5):
        a, b = rng.normal(size=3), rng.normal(size=3)
        r = rotation_between(a, b)
        np.testing.assert_allclose(r @ (a / np.linalg.norm(a)), b / np.linalg.norm(b), atol=1e-9)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-9)
        assert np.linalg.det(r) == pytest.approx(1.0)
