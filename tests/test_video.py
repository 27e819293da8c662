"""Browser-playable video: the MP4 that arlight writes decodes (with PyAV's FFmpeg) as H.264 in
4:2:0, with the index before the data, every frame present and its colours kept."""

from __future__ import annotations

import av
import numpy as np
import pytest

from arlight.core.video import write_mp4


def test_h264_mp4_round_trips_frames_of_odd_size(tmp_path):
    rng = np.random.default_rng(3)
    colours = rng.uniform(0.1, 0.9, (6, 3))
    frames = [np.broadcast_to(c, (37, 50, 3)).astype(np.float32) for c in colours]  # odd height
    path = tmp_path / "sub" / "clip.mp4"
    assert write_mp4(path, frames, fps=12.5) == 6
    data = path.read_bytes()
    assert data.index(b"moov") < data.index(b"mdat")  # +faststart: playable while it loads
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264" and stream.codec_context.pix_fmt == "yuv420p"
        assert float(stream.average_rate) == pytest.approx(12.5)
        decoded = [frame.to_ndarray(format="rgb24") for frame in container.decode(video=0)]
    assert len(decoded) == 6 and decoded[0].shape == (38, 50, 3)
    for image, colour in zip(decoded, colours):
        np.testing.assert_allclose(image[:37].reshape(-1, 3).mean(axis=0) / 255.0, colour, atol=0.02)


def test_no_frames_write_no_file_and_bad_frames_are_refused(tmp_path):
    assert write_mp4(tmp_path / "none.mp4", []) == 0 and not (tmp_path / "none.mp4").exists()
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        write_mp4(tmp_path / "grey.mp4", [np.zeros((8, 8))])
