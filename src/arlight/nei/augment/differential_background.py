"""The differential background (thesis eq. 7.8, figure 7.8, eq. 7.7, section 7.5.1): how much the
virtual object changes the light a real Lambertian surface reflects,

    Delta L(x) ~ (1 + |Hb| / |Ha|) rho / N  sum over w_i in Ha of  Delta L(x, w_i).

N cosine-distributed candidates per pixel are tested against the object's bounding box; those
that miss it (set F, ray 1) contribute nothing and are never traced. Of the hits H, at most
``cache`` (|Ha|) are traced (the first ones drawn: candidates are independent and identically
distributed, so that is a uniformly random subset); the rest (Hb) are accounted for by the
factor |H| / |Ha|. A traced cone looks up the environment (radiance L_r and the distance d_r of
the real surface it meets) and its axis marches the object's volume as a ray up to d_r (a
nearer real surface hides the object: ray 3). Where it meets the object (ray 2), the object's
radiance L_v comes from one diffuse bounce into the environment, shaded by the object's own
body; Delta L(x, w) = (1 - alpha)(L_v - L_r), alpha the transmittance through the object.
Voxel cone tracing composites semi-transparent layers instead of meeting one surface: there the
object is one more layer where the axis first touches it, Delta L(x, w) = (1 - alpha) T (L_v -
L_behind), T the transmittance of the layers in front of it and L_behind the radiance of those
behind (with the horizon clamp of :func:`~arlight.nei.environment.surface_sampling.surface_cone`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.lanes import KeptLanes, count_per_point, sum_per_point, surface_lanes
from arlight.nei.environment.query import EnvironmentQuery
from arlight.nei.environment.surface_sampling import surface_cone
from arlight.nei.lights.coat import coat_transmission, coat_weights
from arlight.nei.object.bounce import diffuse_bounce
from arlight.nei.object.volume import ObjectVolume


@dataclass
class DifferentialPlan:
    """The traced candidates of P surface points: hits ``(P,)`` int, |H| per point; origins and
    unit normals (device, P lanes); directions and solid angles (device, ``cache`` slots per
    point, the first min(|H|, cache) of each filled in drawing order)."""

    samples: int
    cache: int
    origins: object
    normals: object
    directions: object
    solid_angle: object
    hits: np.ndarray

    @classmethod
    def draw(cls, positions: np.ndarray, normals: np.ndarray, volume: ObjectVolume, samples: int, cache: int,
             seed: int = 0, offset: float = 0.01, horizon: float | None = None, lobe=None) -> "DifferentialPlan":
        """Draw the candidates of eq. 7.7 and keep the ones to trace.

        One lane per point loops over its candidates and stores the hits it keeps (a lane per
        candidate would gather its point's data and send every box test to the host).

        Args:
            positions: (P, 3) float, the surface points, metres.
            normals: (P, 3) float, their unit normals.
            volume: the object's volume, whose box the candidates are tested against.
            samples: candidates N per point.
            cache: traced candidates |Ha| per point at most; ``cache`` >= ``samples`` traces
                every hit (the plain estimator of eq. 7.8).
            seed: seed of the points' random streams.
            offset: metres the origins sit off the surface.
            horizon: the environment's cone limit
                (:func:`~arlight.nei.environment.surface_sampling.surface_cone`).
            lobe: draws the candidates instead of the cosine cones, ``lobe(rng)`` ->
                (directions mi.Vector3f, solid angles mi.Float), one per point's lane (a glossy
                lobe: :func:`arlight.nei.augment.glossy_reflection.mirror_lobe`); those below the
                surface are dropped.
        """
        count = len(positions)
        if count == 0:
            return cls(samples, cache, None, None, None, None, np.zeros(0, np.int64))
        origins, n = surface_lanes(positions, normals, offset)
        directions, solid_angle = dr.zeros(mi.Vector3f, count * cache), dr.zeros(mi.Float, count * cache)
        first = dr.arange(mi.UInt32, count) * cache

        def candidate(hits, rng):
            w, cone = surface_cone(n, rng, samples, horizon) if lobe is None else lobe(rng)
            _, _, in_box = volume.box_interval(origins, w)
            in_box &= dr.dot(n, w) > 0
            kept = in_box & (hits < cache)
            dr.scatter(directions, w, first + hits, kept)
            dr.scatter(solid_angle, cone, first + hits, kept)
            return in_box

        hits = count_per_point(count, samples, seed, candidate, "differential candidates")
        dr.eval(origins, n, directions, solid_angle)
        return cls(samples, cache, origins, n, directions, solid_angle, hits)

    @property
    def affected(self) -> np.ndarray:
        """Points with at least one candidate in the object's box: (P,) bool."""
        return self.hits > 0

    def trace(self, reflectance: np.ndarray, volume: ObjectVolume, environment: EnvironmentQuery,
              seed: int = 0, hidden: EnvironmentQuery | None = None, lights=None,
              coat: np.ndarray | None = None) -> np.ndarray:
        """Delta L of eq. 7.8 at the planned points.

        Args:
            reflectance: (P, 3), the points' estimated reflectance (only the :attr:`affected`
                rows are read).
            volume: the object's volume, marched by each traced cone's axis.
            environment: the captured environment; it also lights the object's bounce.
            seed: seed of the bounce's random streams.
            hidden: the environment whose radiance the object hides (default ``environment``):
                the same scene without the lights sampled apart, when they are.
            lights: those lights (:class:`arlight.nei.lights.sampled_lights.SampledLights`),
                sampled apart for the object's bounce too.
            coat: (P,) in [0, 1], the share of a dielectric coat on each point (None: none); its
                rays count as far as the coat lets them through to the diffuse layer.

        Returns:
            (P, 3) float64: Delta L, reference space (0 at points no candidate met the box).
        """
        count = len(self.hits)
        delta = np.zeros((count, 3))
        traced = np.minimum(self.hits, self.cache)
        if not traced.any():
            return delta
        kept = KeptLanes.of(traced, self.cache, self.origins, self.normals)
        hidden = environment if hidden is None else hidden
        o, n, owner_lanes = kept.origins, kept.normals, kept.owner_lanes
        w, cone = device_arrays.take(self.directions, kept.slot_lanes), device_arrays.take(self.solid_angle, kept.slot_lanes)
        # the object blocks the cone's axis as a ray: the widest cones' "largest occupancy along
        # the way" is exact only for convex objects and leaves a concave object's shadow too weak
        ray = dr.zeros(mi.Float, dr.width(w))
        if environment.composites:
            # the object is one more layer where the axis first touches it: seen through the
            # layers in front (cutting the cone where its own opacity passed 1/2 hid the object
            # behind the grazed surface around x), hiding those behind; the cone split there
            # starts off the surface along its normal (VoxelConeTracer.layers_behind)
            hit = volume.march(o, w, ray)
            visible, behind = hidden.layers_behind(o, w, cone, hit.position, n)
        else:
            real = hidden.query(o, w, cone)
            hit = volume.march(o, w, ray, t_limit=real.distance)
            visible, behind = 1.0, real.radiance
        through = coat_transmission(device_arrays.take(coat_weights(coat, count), owner_lanes), dr.dot(n, w))
        share = through * (1.0 - hit.transmittance) * visible  # of the cone the object takes
        # only the lanes that meet the object change anything (usually a minority):
        # the object's bounce, two environment lookups and a march each, runs on those alone
        dr.eval(share, behind, hit.transmittance, hit.distance, hit.position, hit.normal, hit.albedo)
        meets = np.flatnonzero(np.asarray(hit.transmittance) < 1.0)
        if len(meets) == 0:
            return delta
        lanes = device_arrays.uints(meets)
        change = device_arrays.take(share, lanes) * (
            diffuse_bounce(hit.take(lanes), environment, volume.voxel, seed, volume, lights) - device_arrays.take(behind, lanes))
        sums = sum_per_point(kept.owner[meets], device_arrays.host(change), count)
        weight = np.where(traced > 0, self.hits / np.maximum(traced, 1), 0.0)
        return reflectance * sums * (weight / self.samples)[:, None]

