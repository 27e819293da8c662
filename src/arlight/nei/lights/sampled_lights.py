"""Bright light sources taken out of the point cloud and sampled explicitly by the differential
background: the hybrid that thesis section 7.6.6 leaves to future work ("hybrid solutions with
extracted light sources can be desirable. However, extracting them from the point cloud is not
straightforward"), here as an exact split of each sample's radiance.

A sample whose luminance exceeds ``threshold`` keeps ``threshold`` worth of its colour in the
environment and gives the rest, its excess, to a light: a patch at the sample, facing along its
normal, of the area the cloud's density gives it (pi R^2 / n, the n samples within R, twice the
distance to its NEIGHBOURS-th nearest; pi r_k^2 / k alone underestimates a regular lattice's
area). Cones then read an environment without the excess, and each surface point
draws lights in proportion to their power and sends a shadow ray through the object to each
(:class:`LightShadowPlan`): what the object takes of the excess comes from rays to where it is,
instead of from the blurred lookups of the few cones that meet it. Material estimation adds
the lights' irradiance from the same kind of rays (:func:`light_irradiance`), so that the
estimated reflectance and the blocked light match. The split changes no radiance: environment
plus lights is the cloud.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from arlight.core import device_arrays
from arlight.core.alias_table import AliasTable
from arlight.core.backend import dr, mi
from arlight.core.colour import luminance
from arlight.core.lanes import KeptLanes, count_per_point, lane_rng, sum_per_point, surface_lanes
from arlight.core.pointcloud_io import PointCloud
from arlight.nei.environment.distance_impostor import HIDDEN_MARGIN, HIDDEN_TOLERANCE
from arlight.nei.lights.coat import coat_transmission, coat_weights

THRESHOLD_FACTOR = 4.0
"""The default threshold, in multiples of the cloud's median luminance."""
NEIGHBOURS = 8
"""The neighbour whose distance sets the radius a light's area is counted in."""


def sample_areas(positions: np.ndarray, chosen: np.ndarray) -> np.ndarray:
    """The surface area (m^2) each of the samples ``chosen`` (indices into ``positions`` (N, 3))
    stands for, from the cloud's density: pi R^2 / n, the n samples within R, twice the
    distance to its NEIGHBOURS-th nearest. (len(chosen),); empty where the cloud has one sample."""
    if len(chosen) == 0 or len(positions) < 2:
        return np.zeros(0)
    tree, at = cKDTree(positions), positions[chosen]
    distance, _ = tree.query(at, k=min(NEIGHBOURS, len(positions) - 1) + 1)
    radius = 2.0 * distance[:, -1]
    return np.pi * radius**2 / tree.query_ball_point(at, radius, return_length=True)


@dataclass
class ExtractedLights:
    """K lights: positions, normals (unit), radiance (the excess, reference space): (K, 3)
    float32; area: (K,) square metres; threshold: the luminance each gave up above."""

    positions: np.ndarray
    normals: np.ndarray
    radiance: np.ndarray
    area: np.ndarray
    threshold: float

    def __len__(self) -> int:
        return len(self.positions)

    @classmethod
    def split(cls, cloud: PointCloud, threshold: float | None = None) -> tuple["ExtractedLights", PointCloud]:
        """The lights above ``threshold`` (luminance, reference space; default THRESHOLD_FACTOR
        times the median of the lit samples) and the cloud with their excess taken out."""
        lum = luminance(cloud.radiance).astype(np.float64)
        if threshold is None:
            lit = lum[lum > 0]
            threshold = THRESHOLD_FACTOR * float(np.median(lit)) if len(lit) else np.inf
        bright = np.flatnonzero(lum > threshold)
        kept = np.ones(len(cloud))
        kept[bright] = threshold / lum[bright]
        dimmed = (cloud.radiance * kept[:, None]).astype(np.float32)
        area = sample_areas(cloud.positions, bright)
        lights = cls(cloud.positions[bright], cloud.normals[bright], cloud.radiance[bright] - dimmed[bright],
                     area.astype(np.float32), float(threshold))
        return lights, PointCloud(cloud.positions, cloud.normals, dimmed, cloud.confidence, cloud.clipped)

    @property
    def power(self) -> np.ndarray:
        """(K,) luminance times area: what lights are drawn in proportion to (W/sr in luminance)."""
        return luminance(self.radiance) * self.area


@dataclass
class LightSample:
    """One light drawn per lane (as pbrt-v4's ``LightLiSample``).

    Attributes:
        index: mi.UInt32, the drawn light.
        direction: mi.Vector3f, unit, from the surface point towards it.
        distance: mi.Float, metres to it.
        received: mi.Vector3f (RGB), what it sends to the point, weighted for its probability:
            radiance x area / probability x cos x cos' / d^2 (the irradiance estimate, before any
            occluder), 0 where a real surface hides it or it lies behind the point.
    """

    index: object
    direction: object
    distance: object
    received: object


class DeviceLights:
    """:class:`ExtractedLights` on the device, with the alias table they are drawn from
    (``table``): by power, or with ``focus`` (a centre (3,) and a radius, metres) by power over
    max(d^2, radius^2), d the light's distance from the centre, for points within about the radius
    of it (the virtual object: a light a few centimetres from it, drawn by power alone, was drawn
    rarely and then weighted by its 1 / d^2, and left bright speckles on the object). With
    ``focus_share`` below 1 the draw is a mixture: that share of the probability as the focus
    gives it, the rest by power (one pdf, so no weights between strategies are needed). weight is
    radiance x area / probability (mi.Vector3f, RGB), the factor of a drawn light's contribution.
    Lights without power leave none (count 0). :meth:`drawn_otherwise` gives the same lights
    drawn another way, their positions and normals on the device shared."""

    def __init__(self, lights: ExtractedLights, focus: tuple[np.ndarray, float] | None = None,
                 focus_share: float = 1.0) -> None:
        self.source = lights
        self.count = len(lights) if lights.power.sum() > 0 else 0
        self.positions = self.normals = self.weight = self.table = None
        if self.count:
            self.positions = device_arrays.points(lights.positions)
            self.normals = device_arrays.vectors(lights.normals)
            self._draw(focus, focus_share)

    def drawn_otherwise(self, focus: tuple[np.ndarray, float] | None = None, focus_share: float = 1.0) -> "DeviceLights":
        """These lights with ``focus`` and ``focus_share`` as :class:`DeviceLights` takes them, sharing
        this one's device positions and normals (the kitchen's 122k lights: 2.9 MB not uploaded twice)."""
        other = copy.copy(self)
        if other.count:
            other._draw(focus, focus_share)
        return other

    def _draw(self, focus: tuple[np.ndarray, float] | None, focus_share: float) -> None:
        """The table the lights are drawn from and their weights (see the class)."""
        lights = self.source
        power = lights.power.astype(np.float64)
        probability = power / power.sum()
        if focus is not None:
            centre, radius = focus
            focused = power / np.maximum(np.sum((lights.positions - np.asarray(centre)) ** 2, axis=1), radius**2)
            probability = focus_share * focused / focused.sum() + (1.0 - focus_share) * probability
        weight = lights.radiance * (lights.area / np.maximum(probability, 1e-300))[:, None]
        self.weight = device_arrays.vectors(np.where(probability[:, None] > 0, weight, 0.0))
        self.table = AliasTable(probability)

    def towards(self, origins, j):
        """Unit directions (mi.Vector3f) and distances (mi.Float, metres) from ``origins`` to lights ``j``."""
        to_light = dr.gather(mi.Point3f, self.positions, j) - origins
        distance = dr.norm(to_light)
        return to_light / distance, distance

    def drawn(self, origins, normals, bits, visibility) -> LightSample:
        """A light drawn from :attr:`table` with the uniform 32-bit integers ``bits`` (mi.UInt32)
        for surface points (``origins``, unit ``normals``); its ``received`` is 0 where it lies
        behind the surface."""
        j = self.table.sample(bits)
        w, distance = self.towards(origins, j)
        received = self.received(origins, normals, j, w, distance, visibility)
        return LightSample(j, w, distance, dr.select(dr.dot(normals, w) > 0, received, 0.0))

    def received(self, origins, normals, j, w, distance, visibility):
        """What light ``j`` sends to surface points (``origins``, unit ``normals``) along ``w``
        over ``distance`` when nothing blocks it, weighted for its probability: radiance x area /
        probability x cos x cos' / d^2 (mi.Vector3f), 0 where ``visibility`` (DIT or VCT: its
        distance along the ray) finds a real surface in front of the light."""
        real = visibility.query(origins, w, dr.zeros(mi.Float, dr.width(w)))
        seen = real.distance >= distance * (1.0 - HIDDEN_TOLERANCE) - HIDDEN_MARGIN
        geometry = dr.dot(normals, w) * dr.abs(dr.dot(dr.gather(mi.Vector3f, self.normals, j), w)) / dr.square(distance)
        return dr.select(seen, geometry, 0.0) * dr.gather(mi.Vector3f, self.weight, j)


@dataclass
class SampledLights:
    """Lights sampled apart for the virtual object: ``lights``, drawn by power; ``unlit``, the
    environment without them (what its cones read); ``visibility`` (DIT or VCT: its distance
    along a ray) finds the real surfaces that hide a light."""

    lights: DeviceLights
    unlit: object
    visibility: object

    def arriving(self, origins, normals, seed: int, occluder=None, start: float = 0.0) -> LightSample:
        """One light drawn per lane at surface points (``origins``, unit ``normals``, mi types),
        its ``received`` also times its transmittance through ``occluder`` (an ObjectVolume
        marched from ``start`` metres; None: no occluder)."""
        lanes = dr.width(origins)
        sample = self.lights.drawn(origins, normals, lane_rng(lanes, seed).next_uint32(), self.visibility)
        if occluder is not None:
            sample.received = sample.received * occluder.march(
                origins, sample.direction, dr.zeros(mi.Float, lanes), t_limit=sample.distance,
                start=start).transmittance
        return sample


def light_irradiance(positions: np.ndarray, normals: np.ndarray, lights: DeviceLights, visibility, samples: int,
                     seed: int = 0, offset: float = 0.01, coat: np.ndarray | None = None) -> np.ndarray:
    """What the lights add to the mean radiance material estimation divides by, E / pi ``(P, 3)``
    at P points (positions, unit normals ``(P, 3)``), from ``samples`` shadow rays each, drawn in
    proportion to the lights' power; ``visibility`` (DIT or VCT) tells whether a real surface
    hides a light. coat: ``(P,)`` in [0, 1], the share of a dielectric coat on each point
    (None: none; :meth:`arlight.nei.lights.surface_gloss.SurfaceGloss.at_and_coat`), whose rays count as much
    as it lets through to the diffuse layer (:func:`arlight.nei.lights.coat.coat_transmission`)."""
    count = len(positions)
    if count == 0 or lights.count == 0:
        return np.zeros((count, 3))
    origins, n = surface_lanes(positions, normals, offset)
    coat = coat_weights(coat, count)

    def body(k, total, rng):
        light = lights.drawn(origins, n, rng.next_uint32(), visibility)
        return k + 1, total + coat_transmission(coat, dr.dot(n, light.direction)) * light.received, rng

    _, total, _ = dr.while_loop((mi.UInt32(0), dr.zeros(mi.Vector3f, count), lane_rng(count, seed)),
                                lambda k, total, rng: k < samples, body, labels=("k", "total", "rng"),
                                label="light irradiance")
    return device_arrays.host(total) / (np.pi * samples)


@dataclass
class LightShadowPlan:
    """The light samples of P surface points whose shadow rays enter the object's box: hits
    ``(P,)`` int; origins and normals (device, P lanes); the drawn light of each kept sample
    (device, ``samples`` slots per point, the first hits[p] of each filled)."""

    samples: int
    origins: object
    normals: object
    light: object
    hits: np.ndarray

    @classmethod
    def draw(cls, positions: np.ndarray, normals: np.ndarray, lights: DeviceLights, volume, samples: int,
             seed: int = 0, offset: float = 0.01) -> "LightShadowPlan":
        """Draw ``samples`` lights per point (positions, unit normals ``(P, 3)``) in proportion to
        their power; keep those in front of the point whose ray to the light enters ``volume``'s
        box before the light."""
        count = len(positions)
        if count == 0 or lights.count == 0:
            return cls(samples, None, None, None, np.zeros(count, np.int64))
        origins, n = surface_lanes(positions, normals, offset)
        light = dr.zeros(mi.UInt32, count * samples)
        first = dr.arange(mi.UInt32, count) * samples

        def sample(hits, rng):
            j = lights.table.sample(rng.next_uint32())
            w, distance = lights.towards(origins, j)
            t_enter, _, in_box = volume.box_interval(origins, w)
            kept = in_box & (t_enter < distance) & (dr.dot(n, w) > 0)
            dr.scatter(light, j, first + hits, kept)
            return kept

        hits = count_per_point(count, samples, seed, sample, "light samples")
        dr.eval(origins, n, light)
        return cls(samples, origins, n, light, hits)

    @property
    def affected(self) -> np.ndarray:
        """Points with a light sample through the object's box: (P,) bool."""
        return self.hits > 0

    def trace(self, reflectance: np.ndarray, lights: DeviceLights, volume, environment,
              coat: np.ndarray | None = None) -> np.ndarray:
        """Delta L ``(P, 3)`` (reference space) of the lights the object blocks, given the points'
        reflectance ``(P, 3)``: rho / pi times the mean over the drawn samples of minus the
        blocked light's radiance x area / probability x cos x cos' / d^2. A ray counts where
        ``environment`` (its distance along the ray; DIT or VCT, not EM, whose distances are the
        impostor centre's) sees the light: a real surface in front of it hides it from the point
        whether or not the object is there. coat: ``(P,)`` in [0, 1], the share of a dielectric
        coat on each point (None: none; :meth:`arlight.nei.lights.surface_gloss.SurfaceGloss.at_and_coat`),
        whose rays count as much as it lets through to the diffuse layer
        (:func:`arlight.nei.lights.coat.coat_transmission`)."""
        count = len(self.hits)
        if not self.hits.any():
            return np.zeros((count, 3))
        kept = KeptLanes.of(self.hits, self.samples, self.origins, self.normals)
        o, n = kept.origins, kept.normals
        j = dr.gather(mi.UInt32, self.light, kept.slot_lanes)
        w, distance = lights.towards(o, j)
        blocked = 1.0 - volume.march(o, w, dr.zeros(mi.Float, dr.width(w)), t_limit=distance).transmittance
        through = coat_transmission(device_arrays.take(coat_weights(coat, count), kept.owner_lanes), dr.dot(n, w))
        change = -blocked * through * lights.received(o, n, j, w, distance, environment)
        sums = sum_per_point(kept.owner, device_arrays.host(change), count)
        return reflectance * sums / (np.pi * self.samples)
