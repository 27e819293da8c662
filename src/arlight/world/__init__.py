"""The synthetic world: scene descriptions, a Mitsuba renderer of "reality" and ground truth,
and simulated capture devices (a mobile RGB-D camera, static HDR fisheye cameras)."""
