import numpy as np
import pytest
import trimesh

from arlight.core.pointcloud_io import PointCloud, PointCloudError, read_ply, write_ply


def test_round_trip_and_peer_reader(tmp_path, rng):
    n = 500
    normals = rng.normal(size=(n, 3)).astype(np.float32)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    cloud = PointCloud(rng.normal(size=(n, 3)).astype(np.float32), normals,
                       (rng.uniform(size=(n, 3)) * 20).astype(np.float32), rng.uniform(size=n).astype(np.float32),
                       rng.uniform(size=n) < 0.1)
    path = write_ply(tmp_path / "sub" / "points.ply", cloud)
    back = read_ply(path)
    for field in ("positions", "normals", "radiance", "confidence", "clipped"):
        np.testing.assert_array_equal(getattr(back, field), getattr(cloud, field))
    peer = trimesh.load(path)  # an independent PLY reader sees the same points
    np.testing.assert_allclose(np.asarray(peer.vertices), cloud.positions, rtol=1e-6)


def test_malformed_files_name_the_file(tmp_path):
    with pytest.raises(PointCloudError, match="absent.ply"):
        read_ply(tmp_path / "absent.ply")
    bad = tmp_path / "bad.ply"
    bad.write_text("not a ply file")
    with pytest.raises(PointCloudError, match="bad.ply"):
        read_ply(bad)


def test_a_ply_without_clipping_reads_as_unclipped(tmp_path):
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], np.float32)
    trimesh.PointCloud(points).export(tmp_path / "plain.ply")  # x y z only, from another writer
    assert not read_ply(tmp_path / "plain.ply").clipped.any()


def test_clipped_share_weighs_points_by_luminance():
    # Rec. 709 luminance: pure green weighs 0.7152, pure blue 0.0722
    radiance = np.array([[0.0, 2.0, 0.0], [0.0, 0.0, 4.0], [1.0, 1.0, 1.0]], np.float32)
    cloud = PointCloud(np.zeros((3, 3), np.float32), np.zeros((3, 3), np.float32), radiance, np.ones(3, np.float32),
                       np.array([True, False, False]))
    assert cloud.clipped_share() == pytest.approx(2 * 0.7152 / (2 * 0.7152 + 4 * 0.0722 + 1.0), rel=1e-4)
    assert "1 points" in cloud.clipping_note()
    assert PointCloud(*[getattr(cloud, f) for f in ("positions", "normals", "radiance", "confidence")]).clipping_note() is None
    with pytest.raises(ValueError, match="clipped"):
        PointCloud(cloud.positions, cloud.normals, radiance, cloud.confidence, np.zeros(2, bool))
