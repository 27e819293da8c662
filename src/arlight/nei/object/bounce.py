"""One diffuse bounce off the virtual object (thesis section 7.4.4): the radiance the object sends
back where a ray or cone met it, for its own self-shadows with a secondary bounce and for the
differential background's rays that meet it."""

from __future__ import annotations

from arlight.core.backend import dr, mi
from arlight.core.lanes import lane_rng
from arlight.nei.environment.query import EnvironmentQuery, cone_solid_angle
from arlight.nei.environment.surface_sampling import cosine_directions
from arlight.nei.lights.sampled_lights import SampledLights
from arlight.nei.object.volume import ObjectHit, ObjectVolume


def diffuse_bounce(hit: ObjectHit, environment: EnvironmentQuery, offset: float, seed: int,
                   occluder: ObjectVolume | None = None, lights: SampledLights | None = None):
    """The radiance the object sends back along each lane, taken as diffuse: its albedo times
    the environment seen by one cosine-distributed cone from the surface the lane touched.

    With ``occluder`` the cone's axis also marches the object's own volume as a ray, so that the
    object shades itself (its underside does not see the room through its own body). A ray, not
    the cone: a cone this wide reads coarse mip levels that average thin parts of the object
    away; one random ray per lane is unbiased.

    Args:
        hit: where each lane met the object (``ObjectHit``, L lanes; ``position``, outward
            ``normal`` and ``albedo`` are read).
        environment: the captured environment (EM, DIT or VCT).
        offset: metres off the surface the cone starts.
        seed: seed of the lanes' random streams (:func:`arlight.core.lanes.lane_rng`).
        occluder: the object's own volume, or None for no self-occlusion.
        lights: the lights sampled apart; the cone then reads ``lights.unlit`` and one light
            drawn from them adds its irradiance through a shadow ray.

    Returns:
        mi.Color3f (L lanes): outgoing radiance, reference space.
    """
    directions, pdf = cosine_directions(hit.normal, lane_rng(dr.width(hit.normal), seed))
    origins, cone = hit.position + hit.normal * offset, cone_solid_angle(pdf, 1)
    incoming = (environment if lights is None else lights.unlit).query(origins, directions, cone).radiance
    if occluder is not None:
        ray = dr.zeros(mi.Float, dr.width(directions))
        incoming = incoming * occluder.march(origins, directions, ray, start=offset).transmittance
    if lights is not None and lights.lights.count:
        incoming = incoming + lights.arriving(origins, hit.normal, seed + 1, occluder, offset).received / dr.pi
    return mi.Color3f(hit.albedo * incoming)
