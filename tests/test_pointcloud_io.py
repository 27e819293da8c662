import numpy as np
import pytest
import trimesh

from arlight.core.pointcloud_io import PointCloud, PointCloudError, read_ply, write_ply


def test_round_trip_and_peer_reader(tmp_path, rng):
    n = 500
    normals = rng.normal(size=(n, 3)).astype(np.float32)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    cloud = PointCloud(rng.normal(size=(n, 3)).astype(np.float32), normals,
                       (rng.uniform(size=(n, 3)) * 20).astype(np.float32), rng.uniform(size=n).astype(np.float32))
    path = write_ply(tmp_path / "sub" / "points.ply", cloud)
    back = read_ply(path)
    for field in ("positions", "normals", "radiance", "confidence"):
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
