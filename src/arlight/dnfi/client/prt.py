"""Precomputed radiance transfer of a virtual mesh (thesis section 5.2.4, eq. 5.8 and 5.10).

Per vertex v, c_v = sum over cube-map texels t of V(x_v, w_t) max(0, cos theta_t) y(w_t) dw_t:
the SH projection of the unoccluded, cosine-weighted directions, visibility by ray casting the
mesh itself (Mitsuba). Indirect radiance at v is then rho / pi sum_i c_l,i c_v,i (eq. 5.6) with
the light model's radiance SH c_l. Results are cached on disk by the mesh's content.
"""

from __future__ import annotations

import hashlib

import numpy as np

from arlight.core import cubemap, device_arrays, disk_cache, sh
from arlight.core.backend import mi
from arlight.core.mesh import TriangleMesh

PRT_VERSION = 1


def transfer_coefficients(mesh: TriangleMesh, resolution: int = 16, chunk: int = 1 << 21) -> np.ndarray:
    """c_v for every vertex of ``mesh`` (vertex normals required): ``(V, 9)`` float32, from
    6 x ``resolution``^2 directions per vertex (the thesis renders 6 x 32^2)."""
    if mesh.normals is None:
        raise ValueError("PRT needs vertex normals")
    digest = hashlib.sha256(b"".join(np.ascontiguousarray(a).tobytes()
                                     for a in (mesh.vertices, mesh.faces, mesh.normals))).hexdigest()
    key = disk_cache.content_key({"kind": "prt", "version": PRT_VERSION, "resolution": resolution,
                                    "mesh": digest}, [])
    cached = disk_cache.load(key)
    if cached is not None:
        return cached["transfer"]
    scene = mi.load_dict({"type": "scene", "mesh": mesh.to_mitsuba("object")})
    directions = cubemap.texel_directions(resolution).reshape(-1, 3)
    weights = sh.basis(directions) * cubemap.texel_solid_angles(resolution).reshape(-1, 1)  # (T, 9)
    epsilon = 1e-4 * float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))
    per_chunk = max(1, chunk // len(directions))
    transfer = np.zeros((len(mesh.vertices), sh.COUNT), np.float32)
    for start in range(0, len(mesh.vertices), per_chunk):
        points = mesh.vertices[start:start + per_chunk].astype(np.float64)
        normals = mesh.normals[start:start + per_chunk].astype(np.float64)
        cosine = np.clip(normals @ directions.T, 0.0, None)  # (B, T)
        origins = np.repeat(points + normals * epsilon, len(directions), axis=0)
        rays = mi.Ray3f(device_arrays.points(origins), device_arrays.vectors(np.tile(directions, (len(points), 1))))
        blocked = np.asarray(scene.ray_test(rays)).reshape(len(points), len(directions))
        transfer[start:start + len(points)] = ((cosine * ~blocked) @ weights).astype(np.float32)
    disk_cache.store(key, {"transfer": transfer})
    return transfer


def indirect_radiance(transfer: np.ndarray, albedo: np.ndarray, radiance_sh: np.ndarray) -> np.ndarray:
    """Eq. 5.6: rho / pi sum_i c_l,i c_v,i for transfer ``(V, 9)``, albedo (3,) or (V, 3) and the
    light model's radiance SH ``(9, 3)`` of this object: ``(V, 3)``."""
    return np.asarray(albedo) / np.pi * (np.asarray(transfer, np.float64) @ np.asarray(radiance_sh, np.float64))
