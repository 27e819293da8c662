"""Environment mapping (EM, thesis section 7.4.1): the distance impostor's radiance looked up by
direction alone, as if every query started at the impostor's centre (the distant-light
assumption); the stored distances serve the occlusion tests of differential rendering.

EM's occlusion test is per origin: a real point the impostor's centre does not see (the stored
distance towards it is shorter than the point is far: the table top between the object on it
and the floor below) cannot see the object either, so its query reports a real surface right at
the origin (distance 0), which hides the object from all its rays. A point the centre sees gets
the distance the centre sees in the ray's direction."""

from __future__ import annotations

from arlight.nei.distance_impostor import DistanceImpostor
from arlight.nei.environment_query import QueryResult

HIDDEN_TOLERANCE = 0.05  # relative: a point this much farther than the stored distance is hidden
HIDDEN_MARGIN = 0.02  # metres, on top: the depth of a grazing texel changes this much across it


class EnvironmentMapQuery:
    """EM on a :class:`DistanceImpostor`; cones read the mip level of their solid angle."""

    name = "em"

    def __init__(self, impostor: DistanceImpostor) -> None:
        self.impostor = impostor

    def query(self, origins, directions, solid_angle) -> QueryResult:
        import drjit as dr

        from arlight.core.backend import mitsuba

        mi = mitsuba()
        di = self.impostor
        toward = origins - mi.Point3f(*[float(v) for v in di.centre])
        hidden = dr.norm(toward) > di.distance_towards(toward) * (1.0 + HIDDEN_TOLERANCE) + HIDDEN_MARGIN
        distance = dr.select(hidden, 0.0, di.distance_towards(directions))
        return QueryResult(di.radiance_towards(directions, di.level_for(solid_angle)), distance, distance > 0)
