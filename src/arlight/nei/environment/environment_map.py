"""Environment mapping (EM, thesis section 7.4.1): the distance impostor's radiance looked up by
direction alone, as if every query started at the impostor's centre (the distant-light
assumption); the stored distances serve the occlusion tests of differential rendering.

EM's occlusion test is per origin: a real point the impostor's centre does not see
(:meth:`DistanceImpostor.hides`) cannot see the object either, so its query reports a real
surface right at the origin (distance 0), which hides the object from all its rays. A point the
centre sees gets the distance the centre sees in the ray's direction."""

from __future__ import annotations

from arlight.core.backend import dr
from arlight.nei.environment.distance_impostor import DistanceImpostor
from arlight.nei.environment.query import QueryResult


class EnvironmentMapQuery:
    """EM on a :class:`DistanceImpostor`; cones read the mip level of their solid angle."""

    name = "em"
    horizon = None
    composites = False

    def __init__(self, impostor: DistanceImpostor) -> None:
        self.impostor = impostor

    def query(self, origins, directions, solid_angle) -> QueryResult:

        di = self.impostor
        distance = dr.select(di.hides(origins), 0.0, di.distance_towards(directions))
        return QueryResult(di.radiance_towards(directions, di.level_for(solid_angle)), distance, distance > 0)
