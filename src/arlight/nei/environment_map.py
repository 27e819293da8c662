"""Environment mapping (EM, thesis section 7.4.1): the distance impostor's radiance looked up by
direction alone, as if every query started at the impostor's centre (the distant-light
assumption); the stored distance serves the occlusion tests of differential rendering."""

from __future__ import annotations

from arlight.nei.distance_impostor import DistanceImpostor
from arlight.nei.environment_query import QueryResult


class EnvironmentMapQuery:
    """EM on a :class:`DistanceImpostor`; cones read the mip level of their solid angle."""

    name = "em"

    def __init__(self, impostor: DistanceImpostor) -> None:
        self.impostor = impostor

    def query(self, origins, directions, solid_angle) -> QueryResult:
        di = self.impostor
        distance = di.distance_towards(directions)
        return QueryResult(di.radiance_towards(directions, di.level_for(solid_angle)), distance, distance > 0)
