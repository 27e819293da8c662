"""The one question NEI rendering asks of the captured scene (thesis figure 7.6): from ``x``, in
direction ``w``, with this cone aperture, what radiance arrives, from how far, and is anything
there? Environment mapping, distance impostor tracing and voxel cone tracing answer it.

All arrays are Dr.Jit arrays of the active Mitsuba variant, one lane per ray or cone: origins
``mi.Point3f`` (world, metres), directions ``mi.Vector3f`` (unit), apertures ``mi.Float`` as the
cone's solid angle in steradians (0 for a ray).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from arlight.core.backend import dr


@dataclass
class QueryResult:
    """radiance: ``mi.Color3f`` linear RGB in the reference colour space; distance: ``mi.Float``
    metres from the origin to the surface found (inf where none); hit: ``mi.Bool``."""

    radiance: object
    distance: object
    hit: object


class EnvironmentQuery(Protocol):
    """Answers the environment query; ``name`` is the method's short name (em, dit, vct)."""

    name: str
    horizon: float | None
    """How far a cone from a surface may open: at most this fraction of its elevation above the
    tangent plane, None for no limit (see :func:`arlight.nei.environment.surface_sampling.surface_cone`)."""
    composites: bool
    """True where the answer composites semi-transparent layers along the cone (VCT); such a
    query also has ``layers_behind(origins, directions, solid_angle, at, normals)``: for cones
    from surface points (unit ``normals``), the layers' transmittance in front of the points
    ``at`` and the radiance behind them."""

    def query(self, origins, directions, solid_angle) -> QueryResult: ...


def cone_solid_angle(pdf, count: int):
    """Solid angle a sample stands for when ``count`` samples are drawn with density ``pdf``
    (1/sr): 1 / (count pdf) (Colbert and Krivanek 2007's filtered importance sampling)."""
    return dr.rcp(dr.maximum(pdf * float(count), 1e-6))


def cone_diameter(solid_angle, distance):
    """Diameter at ``distance`` metres of a cone of ``solid_angle`` steradians (mi.Float each)."""
    cos_half = dr.clip(1.0 - solid_angle / (2.0 * dr.pi), -1.0, 1.0)
    tan_half = dr.safe_sqrt(1.0 - cos_half * cos_half) / dr.maximum(cos_half, 1e-3)
    return 2.0 * distance * tan_half
