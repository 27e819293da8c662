"""Cosine-distributed directions over the hemispheres of many surface points, on the device
(Mitsuba's warp and frame, a PCG32 stream per lane), for material estimation, the differential
background and diffuse bounces (thesis section 7.5)."""

from __future__ import annotations

from arlight.core.backend import mitsuba


def lane_rng(lanes: int, seed: int):
    """A PCG32 generator with an independent stream per lane (mi.PCG32 of width ``lanes``). The
    seed is opaque: a literal would be compiled into the kernel, and each new seed recompile it."""
    mi = mitsuba()
    import drjit as dr

    return mi.PCG32(lanes, dr.opaque(mi.UInt64, seed), dr.arange(mi.UInt64, lanes))


def cosine_directions(normals, rng):
    """One direction per lane around unit ``normals`` (mi.Vector3f), density cos(theta) / pi:
    (directions mi.Vector3f, pdf mi.Float in 1/sr)."""
    mi = mitsuba()

    local = mi.warp.square_to_cosine_hemisphere(mi.Point2f(rng.next_float32(), rng.next_float32()))
    return mi.Frame3f(normals).to_world(local), mi.warp.square_to_cosine_hemisphere_pdf(local)
