"""Cosine-distributed directions over the hemispheres of many surface points, on the device
(Mitsuba's warp and frame, a PCG32 stream per lane), for material estimation, the differential
background and diffuse bounces (thesis section 7.5)."""

from __future__ import annotations

from arlight.core.backend import dr, mi
from arlight.nei.environment.query import cone_solid_angle


def cosine_directions(normals, rng):
    """One direction per lane around unit ``normals`` (mi.Vector3f), density cos(theta) / pi:
    (directions mi.Vector3f, pdf mi.Float in 1/sr)."""
    local = mi.warp.square_to_cosine_hemisphere(mi.Point2f(rng.next_float32(), rng.next_float32()))
    return mi.Frame3f(normals).to_world(local), mi.warp.square_to_cosine_hemisphere_pdf(local)


def surface_cone(normals, rng, samples: int, horizon: float | None = None):
    """One cosine-distributed cone per lane around unit ``normals`` (mi.Vector3f), drawn from
    ``rng``, standing for one of ``samples`` cones a point: (directions mi.Vector3f, solid angles
    mi.Float, 1 / (samples pdf)).

    With ``horizon`` (an environment's
    :attr:`~arlight.nei.environment.query.EnvironmentQuery.horizon`), a cone's half-angle is at
    most that fraction of its axis's elevation above the tangent plane, so that it never reads the
    surface it starts from. Only VCT needs it: EM's and DIT's lookups do not read the surface
    they start from, and clamping their cones only sharpens their lookups of bright sources
    near the horizon."""
    directions, pdf = cosine_directions(normals, rng)
    solid_angle = cone_solid_angle(pdf, samples)
    if horizon is not None:
        solid_angle = below_horizon(normals, directions, solid_angle, horizon)
    return directions, solid_angle


def below_horizon(normals, directions, solid_angle, horizon: float):
    """Cone solid angles (mi.Float) narrowed so that each cone's half-angle is at most
    ``horizon`` times its axis's elevation above the tangent plane of unit ``normals``
    (see :func:`surface_cone`)."""
    elevation = dr.asin(dr.clip(dr.dot(normals, directions), 0.0, 1.0))
    return dr.minimum(solid_angle, 2.0 * dr.pi * (1.0 - dr.cos(horizon * elevation)))
