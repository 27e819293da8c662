"""The acquisition pipeline on real auto-exposed frames (7-Scenes), against photometric consistency."""

import numpy as np

from arlight.capture import open_capture
from arlight.capture.frame import Capture
from arlight.eval.compensation_metrics import reprojected_log_ratio
from arlight.nei.acquisition.reconstruction import reconstruct
from conftest import require_shared


def test_compensation_makes_real_frames_more_consistent():
    full = open_capture(require_shared("7scenes-redkitchen-every10"))
    capture = Capture(full.format, full.root, full.sources[:12])
    reconstruction = reconstruct(capture)
    frames = list(capture.frames())
    assert all(r.compensation.status == "ok" for r in reconstruction.results)
    raw, compensated = [], []
    for i in range(1, len(frames)):
        raw.append(reprojected_log_ratio(frames[i - 1], frames[i], np.eye(3), np.eye(3)))
        compensated.append(reprojected_log_ratio(frames[i - 1], frames[i], reconstruction.results[i - 1].compensation.C,
                                                 reconstruction.results[i].compensation.C))
    assert np.nanmean(compensated) < np.nanmean(raw)
    assert len(reconstruction.pipeline.grid) > 10000
