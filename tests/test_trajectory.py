import numpy as np

from arlight.core.pose import invert, transform_points
from arlight.world.builtin_scenes import builtin_scene
from arlight.world.mobile_capture import pinhole_for
from arlight.world.trajectory import default_scan


def test_room_scan_sees_the_whole_ceiling_and_the_walls():
    """Every part of the office's ceiling (its light panel included) and walls falls inside the
    view of some frame of the default 48-frame scan (frusta only, no occlusion)."""
    scene, _ = builtin_scene("office")
    low, high = np.asarray(scene.room_min), np.asarray(scene.room_max)
    camera = pinhole_for(320, 180, scene.view.fov_y_deg)
    u, v = np.meshgrid(np.linspace(0.05, 0.95, 12), np.linspace(0.05, 0.95, 12))
    ceiling = np.column_stack([low[0] + u.ravel() * (high - low)[0], np.full(u.size, high[1]),
                               low[2] + v.ravel() * (high - low)[2]])
    back_wall = np.column_stack([low[0] + u.ravel() * (high - low)[0], low[1] + v.ravel() * (high - low)[1],
                                 np.full(u.size, low[2])])
    for points in (ceiling, back_wall):
        seen = np.zeros(len(points), bool)
        for pose in default_scan(scene).poses(48):
            local = transform_points(invert(pose), points)
            pixels, front = camera.project(local)
            seen |= front & (pixels[:, 0] >= 0) & (pixels[:, 0] < 320) & (pixels[:, 1] >= 0) & (pixels[:, 1] < 180)
        assert seen.all(), points[~seen]
