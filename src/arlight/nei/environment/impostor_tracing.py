"""Distance impostor tracing (DIT, Szirmay-Kalos et al. 2005; thesis sections 7.4.1 and 7.4.5).

A ray ``r(t) = x + t w`` seen from the impostor's centre c meets the stored surface where
``f(t) = |r(t) - c| - l(r(t) - c)`` changes sign from negative (in front of the surface) to
positive (behind it), l being the stored distance in that direction. A linear search over
geometrically growing t brackets the first such crossing, secant steps refine it (the method's
"iterative secant refinement of the lookup direction"). The search runs on the most detailed
level; a cone's radiance is then read at the level of its footprint seen from the centre, but
never coarser than its own solid angle (EM's level): the blur of coarse levels is a bias of the
differential estimator (it averages a bright source behind the object with its surroundings),
and a cone from a point farther from its hit than the centre would otherwise read coarser than
EM does.
Rays whose search finds no crossing fall back to the environment-map lookup of their direction.
A ray from a point the centre does not see starts behind the stored surface, where the search
cannot tell what lies between it and the centre: as in EM, its query reports a real surface at
the origin (distance 0), so that it cannot see the object (reporting nothing in the way would
lay a haze of false shadows over surfaces hidden from the object).
"""

from __future__ import annotations

import numpy as np

from arlight.core.backend import dr, mi
from arlight.nei.environment.distance_impostor import DistanceImpostor
from arlight.nei.environment.query import QueryResult


class ImpostorTracer:
    """DIT on a :class:`DistanceImpostor`. search_steps: linear-search samples; secant_steps:
    refinements; near: metres, where the search starts (rays leave surfaces)."""

    name = "dit"
    horizon = None
    composites = False

    def __init__(self, impostor: DistanceImpostor, search_steps: int = 10, secant_steps: int = 4,
                 near: float = 0.01) -> None:
        self.impostor, self.search_steps, self.secant_steps, self.near = impostor, search_steps, secant_steps, near
        self.far = float(2.0 * impostor.distance.max())

    def _offset(self, relative, directions, t):
        """f(t) (mi.Float) and the point r(t) - c (mi.Vector3f)."""
        point = relative + directions * t
        return dr.norm(point) - self.impostor.distance_towards(point), point

    def query(self, origins, directions, solid_angle) -> QueryResult:
        di = self.impostor
        c = [float(v) for v in di.centre]
        relative = mi.Vector3f(origins.x - c[0], origins.y - c[1], origins.z - c[2])
        far = dr.norm(relative) + self.far
        ratio = far / self.near
        t_lo = mi.Float(self.near)
        f_lo, _ = self._offset(relative, directions, t_lo)
        t_hi, f_hi = mi.Float(far), mi.Float(1.0)
        found = mi.Bool(False)
        for k in range(1, self.search_steps + 1):
            t_k = self.near * dr.power(ratio, k / self.search_steps)
            f_k, _ = self._offset(relative, directions, t_k)
            crossing = ~found & (f_lo < 0) & (f_k >= 0)
            t_hi, f_hi = dr.select(crossing, t_k, t_hi), dr.select(crossing, f_k, f_hi)
            found |= crossing
            t_lo, f_lo = dr.select(found, t_lo, t_k), dr.select(found, f_lo, f_k)
        t = t_hi
        for _ in range(self.secant_steps):
            t = t_lo + (t_hi - t_lo) * (-f_lo) / dr.maximum(f_hi - f_lo, 1e-9)
            f, _ = self._offset(relative, directions, t)
            below = f < 0
            t_lo, f_lo = dr.select(below, t, t_lo), dr.select(below, f, f_lo)
            t_hi, f_hi = dr.select(below, t_hi, t), dr.select(below, f_hi, f)
        point = relative + directions * t
        seen = dr.squared_norm(point)
        # the cone's footprint at the hit, t^2 Omega, subtends t^2 Omega / |p - c|^2 from the centre
        footprint = solid_angle * t * t / dr.maximum(seen, 1e-8)
        lookup = dr.select(found, point, directions)
        level = di.level_for(dr.minimum(dr.select(found, footprint, solid_angle), solid_angle))  # see the docstring
        distance = dr.select(di.hides(origins), 0.0, dr.select(found, t, mi.Float(np.inf)))
        return QueryResult(di.radiance_towards(lookup, level), distance, found)
