"""Voxel cone tracing (VCT, Crassin et al. 2011; thesis sections 7.4.1 and 7.4.5) through the
scene's :class:`~arlight.nei.environment.scene_volume.SceneVolume`.

A cone marches front to back from ``start_voxels`` voxels past its origin; at distance t its
diameter is that of its solid angle (at least one voxel), it reads the mip level whose voxels are
that wide (trilinearly within a level and linearly between levels, as Crassin et al.'s hardware
filtering does), steps half a diameter, and composites ``C += (1 - A) a' c, A += (1 - A) a'``
with the opacity a' of the read (times ``SURFACE_BOOST``, at most 1) corrected for the step
length. It stops when A exceeds ``opaque`` or the cone leaves the volume. The radiance returned
is C / A (what the cone saw, normalised), the distance the t where A first passed 1/2.
"""

from __future__ import annotations

import numpy as np

from arlight.core.backend import dr, mi
from arlight.nei.environment.query import QueryResult, cone_diameter
from arlight.nei.environment.scene_volume import SceneVolume

# A surface fills one voxel of the finest level: read trilinearly, its opacity rises and falls
# over two voxels and reaches 1 only at the voxel's centre, so a cone crossing a one-voxel wall
# let some light through (tests/test_nei_rendering.py: test_cone_layers_split_at_a_distance).
# Half-voxel steps always land a read of at least 3/4 on the crossing; times 1.5 it is opaque.
SURFACE_BOOST = 1.5


class VoxelConeTracer:
    """VCT through ``volume``; start_voxels: offset from the origin against self-occlusion;
    opaque: accumulated opacity at which a cone stops.

    Trilinear lookups, because the nearest voxel of a level put every cone from a surface on the
    same lattice of samples, and the error then jumped with the start offset; trilinear with
    :data:`SURFACE_BOOST` does not depend on it (docs/design-notes.md)."""

    name = "vct"
    # a cone reads voxels as wide as itself, trilinearly, so a surface shows up to about one
    # diameter off its plane: a cone from a surface opening up to its full elevation grazes the
    # surface's own voxels all the way and stops in the surface it left. At half its elevation it
    # clears them.
    horizon = 0.5
    composites = True

    def __init__(self, volume: SceneVolume, start_voxels: float = 2.0, opaque: float = 0.95,
                 lift_voxels: float = 1.5) -> None:
        self.volume, self.start_voxels, self.opaque = volume, start_voxels, opaque
        self.lift_voxels = lift_voxels

    def query(self, origins, directions, solid_angle) -> QueryResult:
        return self._march(origins, directions, solid_angle, None)[0]

    def layers_behind(self, origins, directions, solid_angle, at, normals):
        """Split cones from surface points (``origins``, unit ``normals``, mi.Vector3f) where
        they reach the points ``at`` (mi.Point3f): (transmittance of the layers in front, mi.Float;
        the radiance the layers behind composite, normalised, mi.Color3f).

        These cones start ``lift_voxels`` voxels above the surface along its normal, so that what
        lies behind the split is what an object there hides, not the surface the cone starts from
        (a plane cannot see itself). Without the lift, cones from a table towards an object on it
        composite so much of the table that the dark table stands for what the object hides, and
        the shadow comes out too weak."""
        lifted = origins + normals * (self.lift_voxels * float(self.volume.voxel))
        _, transmittance, behind = self._march(lifted, directions, solid_angle, dr.norm(at - lifted))
        return transmittance, behind

    def _march(self, origins, directions, solid_angle, split):
        v = self.volume
        voxel = float(v.voxel)
        inv_voxel = 1.0 / voxel
        low = [float(x) for x in v.origin]
        extent = [float(n) for n in v.shape]
        t_max = float(np.linalg.norm(np.array(v.shape) * voxel))
        pyramid = v.pyramid
        n = dr.width(directions)

        def inside(p):
            ok = mi.Bool(True)
            for axis in range(3):
                ok &= (p[axis] >= 0.0) & (p[axis] < extent[axis])
            return ok

        split = dr.full(mi.Float, np.inf, n) if split is None else split

        def cond(t, colour, alpha, hit_t, front_colour, front_alpha):
            p = mi.Point3f(*[(origins[a] + directions[a] * t - low[a]) * inv_voxel for a in range(3)])
            return (alpha < self.opaque) & (t < t_max) & inside(p)

        def body(t, colour, alpha, hit_t, front_colour, front_alpha):
            in_front = t < split
            p = mi.Point3f(*[(origins[a] + directions[a] * t - low[a]) * inv_voxel for a in range(3)])
            diameter = dr.maximum(cone_diameter(solid_angle, t), voxel)
            level = dr.log2(diameter * inv_voxel)
            r, g, b, a = pyramid.sample(p, level, trilinear=True)
            # opacity of a half-diameter step
            corrected = 1.0 - dr.sqrt(dr.maximum(1.0 - dr.minimum(SURFACE_BOOST * a, 1.0), 0.0))
            weight = (1.0 - alpha) * corrected
            colour = colour + mi.Color3f(r, g, b) * (weight / dr.maximum(a, 1e-6))
            alpha = alpha + weight
            hit_t = dr.select((hit_t == np.inf) & (alpha >= 0.5), t, hit_t)
            front_colour = dr.select(in_front, colour, front_colour)
            front_alpha = dr.select(in_front, alpha, front_alpha)
            return t + 0.5 * diameter, colour, alpha, hit_t, front_colour, front_alpha

        state = (mi.Float(self.start_voxels * voxel) + dr.zeros(mi.Float, n), dr.zeros(mi.Color3f, n),
                 dr.zeros(mi.Float, n), dr.full(mi.Float, np.inf, n), dr.zeros(mi.Color3f, n), dr.zeros(mi.Float, n))
        _, colour, alpha, hit_t, front_colour, front_alpha = dr.while_loop(
            state, cond, body, labels=("t", "colour", "alpha", "hit_t", "front_colour", "front_alpha"),
            label="voxel cone tracing")
        behind = (colour - front_colour) / dr.maximum(alpha - front_alpha, 1e-6)
        return QueryResult(colour / dr.maximum(alpha, 1e-6), hit_t, alpha > 0.0), 1.0 - front_alpha, behind
