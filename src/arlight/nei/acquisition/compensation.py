"""Colour compensation estimation (thesis section 7.2): the transform C_t that maps the current
frame's linearised colours into the reference space of frame 0.

Weights (eq. 7.1): w_i = (1 - min(1, d_hs(C_{t-1} u_i, r_i)))^beta (see :mod:`pair_selection`), beta = 2 for the approximation A_t
and 8 for C_t. A_t = diag(sum r w / sum u w) per channel. C_t (eq. 7.4) =
((U W^2 U^T + gamma I)^-1 (U W^2 R^T + gamma A_t))^T with gamma = 5e-2. C_0 = I. With fewer than
2,000 pairs a frame uses A_t and is marked approximated (it adds no environment samples); a
singular or non-finite estimate marks it failed (it keeps C_{t-1} and adds nothing).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from arlight.nei.acquisition.pair_selection import PairSelection, SelectionSettings, select_pairs

Status = Literal["ok", "approximated", "failed"]


@dataclass(frozen=True)
class CompensationSettings:
    beta_approximation: float = 2.0
    beta_linear: float = 8.0
    regularisation: float = 5e-2
    min_pairs: int = 2000
    max_condition: float = 1e4
    selection: SelectionSettings = field(default_factory=SelectionSettings)


def pair_weights(hs_distance: np.ndarray, beta: float) -> np.ndarray:
    """Eq. 7.1: (1 - min(1, d))^beta for hue-saturation distances d (n,)."""
    return (1.0 - np.minimum(1.0, hs_distance)) ** beta


def approximation(u: np.ndarray, r: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """A_t: per-channel ratio of weighted reference and input sums, as a 3x3 diagonal matrix."""
    numerator, denominator = weights @ r, weights @ u  # matrix products: much faster than summing the axis
    scale = np.where(denominator > 0, numerator / np.where(denominator > 0, denominator, 1.0), 1.0)
    return np.diag(scale)


def linear_estimate(u: np.ndarray, r: np.ndarray, weights: np.ndarray, prior: np.ndarray,
                    regularisation: float) -> np.ndarray:
    """C_t of eq. 7.4 from pairs u, r (n, 3), weights w_i (n,) and the prior A_t (3x3)."""
    u64, r64, w = np.asarray(u, np.float64), np.asarray(r, np.float64), np.asarray(weights, np.float64)
    w = w / max(w.sum(), 1e-12)  # weighted means: gamma then means the same for any number of pairs
    uw = u64.T * w
    uwu, uwr = uw @ u64, uw @ r64
    transposed = np.linalg.solve(uwu + regularisation * np.eye(3), uwr + regularisation * np.asarray(prior).T)
    return transposed.T


@dataclass
class FrameCompensation:
    """One frame's result: status, C (3x3, input linear -> reference linear), its inverse, A, pair counts."""

    index: int
    status: Status
    C: np.ndarray
    C_inverse: np.ndarray
    A: np.ndarray
    pairs: int
    counts: dict[str, int]
    selection: PairSelection | None = None

    def to_json(self) -> dict:
        return {"index": self.index, "status": self.status, "C": self.C.tolist(), "C_inverse": self.C_inverse.tolist(),
                "A": self.A.tolist(), "pairs": self.pairs, "counts": self.counts}


class ColourCompensator:
    """Estimates C_t frame after frame; keeps C_{t-1} for the fine filter of the next frame."""

    def __init__(self, settings: CompensationSettings = CompensationSettings()) -> None:
        self.settings = settings
        self.previous = np.eye(3)
        self.frames = 0

    def start_from(self, previous: np.ndarray) -> None:
        """Continue against an existing reference (a finished reconstruction): the next frame is
        estimated, not taken as the reference, with ``previous`` (3x3) as C_{t-1}."""
        self.previous, self.frames = np.asarray(previous, np.float64), max(self.frames, 1)

    def update(self, index: int, input_ldr: np.ndarray, reference: np.ndarray,
               has_reference: np.ndarray) -> FrameCompensation:
        """Estimate the frame's transform from its LDR input (H, W, 3) and the splatted reference."""
        s = self.settings
        if self.frames == 0 or not has_reference.any():
            first = self.frames == 0
            self.frames += 1
            identity = np.eye(3) if first else self.previous
            status: Status = "ok" if first else "failed"
            return FrameCompensation(index, status, identity, np.linalg.inv(identity), identity, 0, {})
        self.frames += 1
        selection = select_pairs(input_ldr, reference, has_reference, self.previous, s.selection)
        n = len(selection.u)
        a = approximation(selection.u, selection.r, pair_weights(selection.hs_distance, s.beta_approximation))
        status = "ok"
        if n < s.min_pairs:
            status, c = "approximated", a
        else:
            c = linear_estimate(selection.u, selection.r, pair_weights(selection.hs_distance, s.beta_linear), a,
                                s.regularisation)
        if not np.all(np.isfinite(c)) or np.linalg.cond(c) > s.max_condition or np.any(np.diag(a) <= 0):
            return FrameCompensation(index, "failed", self.previous, np.linalg.inv(self.previous), a, n,
                                     selection.counts(), selection)
        self.previous = c
        return FrameCompensation(index, status, c, np.linalg.inv(c), a, n, selection.counts(), selection)


def apply_transform(linear: np.ndarray, transform: np.ndarray) -> np.ndarray:
    """Apply a 3x3 colour transform to linear colours (..., 3) -> (..., 3) float32."""
    return (np.asarray(linear, np.float32) @ np.asarray(transform, np.float32).T).astype(np.float32)
