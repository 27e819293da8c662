"""Captures: frames of LDR colour, depth and pose, and readers/writers of capture formats."""

from arlight.capture.detect import FORMATS, open_capture
from arlight.capture.frame import Capture, CaptureError, Frame, FrameError, FrameSource

__all__ = ["Capture", "CaptureError", "Frame", "FrameError", "FrameSource", "FORMATS", "open_capture"]
