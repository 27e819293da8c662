"""Cosine-distributed directions over the hemispheres of many surface points, on the device
(Mitsuba's warp and frame, a PCG32 stream per lane), for material estimation, the differential
background and diffuse bounces (thesis section 7.5)."""

from __future__ import annotations

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import mitsuba
from arlight.nei.environment_query import cone_solid_angle


def lane_rng(lanes: int, seed: int):
    """A PCG32 generator with an independent stream per lane (mi.PCG32 of width ``lanes``): the
    state and stream of each come from hashing (seed, lane) with TEA, as Mitsuba's independent
    sampler seeds its lanes. PCG32 seeded with the seed itself and the lane as stream gave
    neighbouring lanes and consecutive seeds related sequences: pairs of neighbouring lanes'
    first numbers failed a 10 x 10 uniformity test (chi^2 204 for 99 degrees of freedom; TEA 115),
    and the 4th numbers of seeds 5 and 6 correlated by -0.026 over 100k lanes. The seed is
    opaque: a literal would be compiled into the kernel, and each new seed recompile it."""
    mi = mitsuba()
    import drjit as dr

    state, stream = mi.sample_tea_32(dr.opaque(mi.UInt32, seed), dr.arange(mi.UInt32, lanes))
    return mi.PCG32(lanes, mi.UInt64(state), mi.UInt64(stream))


def cosine_directions(normals, rng):
    """One direction per lane around unit ``normals`` (mi.Vector3f), density cos(theta) / pi:
    (directions mi.Vector3f, pdf mi.Float in 1/sr)."""
    mi = mitsuba()

    local = mi.warp.square_to_cosine_hemisphere(mi.Point2f(rng.next_float32(), rng.next_float32()))
    return mi.Frame3f(normals).to_world(local), mi.warp.square_to_cosine_hemisphere_pdf(local)


def surface_cones(positions: np.ndarray, normals: np.ndarray, samples: int, seed: int, offset: float,
                  horizon: float | None = None):
    """``samples`` cosine-distributed cones per surface point (positions, unit normals (P, 3)):
    origins ``offset`` metres off the surface, directions and solid angles 1 / (samples pdf),
    P samples lanes, point-major (mi.Point3f, mi.Vector3f, mi.Float).

    With ``horizon`` (an environment's
    :attr:`~arlight.nei.environment_query.EnvironmentQuery.horizon`), a cone's half-angle is at
    most that fraction of its axis's elevation above the tangent plane, so that it never reads the
    surface it starts from. Only VCT needs it: clamping EM's and DIT's cones at the horizon
    sharpened their lookups of bright windows near it and raised the office's difference-image
    error from the true radiance from 42 to 49 % (from the capture it fell by one point)."""
    mi = mitsuba()
    import drjit as dr

    lanes = len(positions) * samples
    owner = dr.arange(mi.UInt32, lanes) // samples
    n = dr.gather(mi.Vector3f, device_arrays.vectors(normals), owner)
    origins = dr.gather(mi.Point3f, device_arrays.points(positions), owner) + n * offset
    directions, solid_angle = surface_cone(n, lane_rng(lanes, seed), samples, horizon)
    return origins, directions, solid_angle


def surface_cone(normals, rng, samples: int, horizon: float | None = None):
    """One cone of :func:`surface_cones` per lane around unit ``normals`` (mi.Vector3f), drawn
    from ``rng``: (directions mi.Vector3f, solid angles mi.Float)."""
    import drjit as dr

    directions, pdf = cosine_directions(normals, rng)
    solid_angle = cone_solid_angle(pdf, samples)
    if horizon is not None:
        elevation = dr.asin(dr.clip(dr.dot(normals, directions), 0.0, 1.0))
        solid_angle = dr.minimum(solid_angle, 2.0 * dr.pi * (1.0 - dr.cos(horizon * elevation)))
    return directions, solid_angle
