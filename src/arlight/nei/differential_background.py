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
behind (on the office this took VCT's error from 79.8 to 72.9 % with the horizon clamp of
:func:`~arlight.nei.surface_sampling.surface_cones`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import mitsuba
from arlight.nei.environment_query import EnvironmentQuery
from arlight.nei.object_volume import ObjectVolume
from arlight.nei.surface_sampling import surface_cones


@dataclass
class DifferentialPlan:
    """The candidates of P surface points: origins, directions, solid angles (device, P N lanes);
    hits ``(P,)`` int, |H| per point; chosen: lanes to trace (int64, sorted), at most ``cache``
    per point."""

    samples: int
    cache: int
    origins: object
    directions: object
    solid_angle: object
    hits: np.ndarray
    chosen: np.ndarray

    @classmethod
    def draw(cls, positions: np.ndarray, normals: np.ndarray, volume: ObjectVolume, samples: int, cache: int,
             seed: int = 0, offset: float = 0.01, horizon: float | None = None) -> "DifferentialPlan":
        """Draw ``samples`` candidates per point (positions, unit normals ``(P, 3)``) and select the
        traced ones; ``cache`` >= ``samples`` traces every hit (the plain estimator of eq. 7.8);
        horizon: the environment's (:func:`~arlight.nei.surface_sampling.surface_cones`)."""
        import drjit as dr

        count = len(positions)
        if count == 0:
            empty = np.zeros(0, np.int64)
            return cls(samples, cache, None, None, None, empty, empty)
        origins, directions, solid_angle = surface_cones(positions, normals, samples, seed, offset, horizon)
        _, _, in_box = volume.box_interval(origins, directions)
        dr.eval(origins, directions, solid_angle, in_box)
        box = np.asarray(in_box).reshape(count, samples)
        rank = np.cumsum(box, axis=1)
        chosen = np.flatnonzero(box & (rank <= cache))
        return cls(samples, cache, origins, directions, solid_angle, box.sum(axis=1), chosen)

    @property
    def affected(self) -> np.ndarray:
        """Points with at least one candidate in the object's box: (P,) bool."""
        return self.hits > 0

    def trace(self, reflectance: np.ndarray, volume: ObjectVolume, environment: EnvironmentQuery,
              seed: int = 0) -> np.ndarray:
        """Delta L ``(P, 3)`` (reference space) given the reflectance ``(P, 3)`` of the points
        (only rows of :attr:`affected` points are read)."""
        import drjit as dr

        mi = mitsuba()
        count = len(self.hits)
        delta = np.zeros((count, 3))
        if len(self.chosen) == 0:
            return delta
        index = device_arrays.uints(self.chosen)
        o, w, cone = (device_arrays.take(a, index) for a in (self.origins, self.directions, self.solid_angle))
        # the object blocks the cone's axis as a ray: the widest cones' "largest occupancy along
        # the way" is exact only for convex objects and left the Bunny's shadow 25 % too weak
        ray = dr.zeros(mi.Float, dr.width(w))
        if environment.composites:
            # the object is one more layer where the axis first touches it: seen through the
            # layers in front (cutting the cone where its own opacity passed 1/2 hid the object
            # behind the grazed surface around x), hiding those behind
            hit = volume.march(o, w, ray)
            visible, hidden = environment.layers_behind(o, w, cone, dr.norm(hit.position - o))
        else:
            real = environment.query(o, w, cone)
            hit = volume.march(o, w, ray, t_limit=real.distance)
            visible, hidden = 1.0, real.radiance
        change = (1.0 - hit.transmittance) * visible * (hit.bounce(environment, volume.voxel, seed, volume) - hidden)
        per_lane = device_arrays.host(change)
        owner = self.chosen // self.samples
        sums = np.stack([np.bincount(owner, per_lane[:, c], minlength=count) for c in range(3)], axis=1)
        traced = np.minimum(self.hits, self.cache)
        weight = np.where(traced > 0, self.hits / np.maximum(traced, 1), 0.0)
        return reflectance * sums * (weight / self.samples)[:, None]
