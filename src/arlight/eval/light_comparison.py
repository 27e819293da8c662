"""The light representations compared in thesis figure 5.12, all made from the same radiance
atlas of one server update and all rendered by the same client:

- ``vpl``: classic VPLs, ``count`` texels importance-sampled from the whole radiance atlas
  (direct and indirect light alike), each carrying I(t) / (N p(t)), no SH;
- ``vpl_split``: the same VPLs drawn from the direct atlas, the indirect light as SH;
- ``vpl_clustered``: those VPLs grouped by k-means into as many clusters as the model has VALs
  (Dong et al. 2009), each cluster one light at its intensity-weighted centre, plus SH;
- ``val``: the server's virtual area lights plus SH (the thesis's method);
- ``prt``: SH of the whole radiance alone, no lights.
"""

from __future__ import annotations

import numpy as np

from arlight.core.colour import luminance
from arlight.core.sampling import ImageDistribution, hammersley
from arlight.dnfi.light_model import LightModel
from arlight.dnfi.server.vals import clustering_features, initial_centres, kmeans, nearest_centre

METHODS = ("vpl", "vpl_split", "vpl_clustered", "val", "prt")


def sample_vpls(position: np.ndarray, normal: np.ndarray, area: np.ndarray, radiance: np.ndarray,
                count: int, shift: float = 0.0) -> LightModel:
    """``count`` VPLs importance-sampled by luminous intensity from atlas texels (position,
    normal, radiance (K, 3), area (K,)), by the inverse CDF at Hammersley points rotated by
    ``shift`` of one stratum, 1 / count (Cranley-Patterson; each shift in [0, 1) is another
    equally good set)."""
    intensity = radiance * area[:, None]
    weight = luminance(intensity) * (area > 0)
    total = float(weight.sum())
    if total <= 0:
        return LightModel(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    points = ImageDistribution(weight[None, :]).sample((hammersley(count) + shift / count) % 1.0)
    texels = np.clip(points[:, 0].astype(int), 0, len(weight) - 1)
    share = total / (count * weight[texels])
    return LightModel(position[texels], normal[texels], intensity[texels] * share[:, None], area[texels])


def cluster_vpls(vpls: LightModel, clusters: int, normal_weight: float = 0.5, iterations: int = 50) -> LightModel:
    """Group VPLs into ``clusters`` lights: summed intensity and area, intensity-weighted
    position, area-weighted mean normal."""
    features = clustering_features(vpls.positions.astype(np.float64), vpls.normals.astype(np.float64), normal_weight)
    count = min(clusters, len(features))
    centres = kmeans(features, initial_centres(features, count), iterations)
    label = nearest_centre(features, centres)
    weight = luminance(vpls.intensity).astype(np.float64)

    def per_cluster(values: np.ndarray) -> np.ndarray:
        return np.stack([np.bincount(label, weights=values[:, c], minlength=count) for c in range(values.shape[1])],
                        axis=1)

    used = np.bincount(label, minlength=count) > 0
    position = per_cluster(vpls.positions * weight[:, None])[used] / per_cluster(weight[:, None])[used]
    normal = per_cluster(vpls.normals * vpls.area[:, None])[used]
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    return LightModel(position, normal, per_cluster(vpls.intensity)[used],
                      np.bincount(label, weights=vpls.area, minlength=count)[used])


def method_models(model: LightModel, frame, project_sh, vpl_count: int = 512, shift: float = 0.0
                  ) -> dict[str, LightModel]:
    """The five light models of the comparison. model: the server's (VALs + indirect SH);
    frame: the server's atlases of that update (an AtlasFrame: ``atlas``, the seen texels with
    their radiance, and ``direct``); project_sh: texel radiance (K, 3) -> SH (objects, 9, 3),
    the server's projection; shift: the VPL sets' rotation (see :func:`sample_vpls`)."""
    geometry = frame.atlas
    area, full, direct = geometry.area, geometry.radiance, frame.direct
    all_light = sample_vpls(geometry.position, geometry.normal, area, full, vpl_count, shift)
    direct_light = sample_vpls(geometry.position, geometry.normal, area, direct, vpl_count, shift)
    no_sh = np.zeros_like(model.sh)
    clustered = cluster_vpls(direct_light, model.count)
    none = np.zeros((0, 3))
    return {
        "vpl": LightModel(all_light.positions, all_light.normals, all_light.intensity, all_light.area, no_sh),
        "vpl_split": LightModel(direct_light.positions, direct_light.normals, direct_light.intensity,
                                direct_light.area, model.sh),
        "vpl_clustered": LightModel(clustered.positions, clustered.normals, clustered.intensity, clustered.area,
                                    model.sh),
        "val": model,
        "prt": LightModel(none, none, none, np.zeros(0), project_sh(full)),
    }
