"""One Dr.Jit lane per surface point: its own random stream, a loop drawing a point's samples,
and the host-side bookkeeping of which lane a kept sample belongs to.

Many estimators here (material estimation, the differential background, the lights sampled
apart) draw N candidates per point, keep some of them in a fixed number of slots per point, and
sum what the kept ones return back onto their points. These are the shared pieces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi


def lane_rng(lanes: int, seed: int):
    """A PCG32 generator with an independent stream per lane (mi.PCG32 of width ``lanes``): the
    state and stream of each come from hashing (seed, lane) with TEA, as Mitsuba's independent
    sampler seeds its lanes. PCG32 seeded with the seed itself and the lane as stream gave
    neighbouring lanes and consecutive seeds related sequences: pairs of neighbouring lanes'
    first numbers failed a 10 x 10 uniformity test (chi^2 204 for 99 degrees of freedom; TEA 115),
    and the 4th numbers of seeds 5 and 6 correlated by -0.026 over 100k lanes. The seed is
    opaque: a literal would be compiled into the kernel, and each new seed recompile it."""
    state, stream = mi.sample_tea_32(dr.opaque(mi.UInt32, seed), dr.arange(mi.UInt32, lanes))
    return mi.PCG32(lanes, mi.UInt64(state), mi.UInt64(stream))


def count_per_point(count: int, samples: int, seed: int, draw, label: str) -> np.ndarray:
    """Run ``draw(hits, rng)`` ``samples`` times on ``count`` lanes, one per point, each with its
    own random stream (:func:`lane_rng` of ``seed``); ``draw`` stores what it keeps at slot
    ``hits`` of its point and returns which lanes to count (mi.Bool). Returns the counts
    ``(count,)`` int64. ``label`` names the loop in Dr.Jit's kernels."""
    def body(k, hits, rng):
        return k + 1, dr.select(draw(hits, rng), hits + 1, hits), rng

    _, hits, _ = dr.while_loop((mi.UInt32(0), dr.zeros(mi.UInt32, count), lane_rng(count, seed)),
                               lambda k, hits, rng: k < samples, body, labels=("k", "hits", "rng"), label=label)
    return np.asarray(hits).astype(np.int64)


def kept_slots(kept: np.ndarray, slots: int) -> tuple[np.ndarray, np.ndarray]:
    """Lanes for the kept samples of points that keep ``kept`` ``(P,)`` each, stored from the start
    of their ``slots`` slots: (owner point, slot) ``(sum(kept),)`` int64 each."""
    owner = np.repeat(np.arange(len(kept)), kept)
    return owner, owner * slots + np.arange(len(owner)) - np.repeat(np.cumsum(kept) - kept, kept)


def sum_per_point(owner: np.ndarray, per_lane: np.ndarray, count: int) -> np.ndarray:
    """Sums ``(count, 3)`` of the lanes' values ``(L, 3)`` by their ``owner`` ``(L,)`` point."""
    return np.stack([np.bincount(owner, per_lane[:, c], minlength=count) for c in range(3)], axis=1)


def surface_lanes(positions: np.ndarray, normals: np.ndarray, offset: float):
    """One lane per surface point: (origins mi.Point3f, ``offset`` metres off the surface along
    the normal; unit normals mi.Vector3f) of ``positions`` and ``normals`` (P, 3)."""
    n = device_arrays.vectors(normals)
    return device_arrays.points(positions) + n * offset, n


@dataclass
class KeptLanes:
    """One lane per kept sample of P points (:func:`kept_slots`).

    Attributes:
        owner: (L,) int64 host, each lane's point.
        owner_lanes: mi.UInt32 (L lanes), the same on the device.
        slot_lanes: mi.UInt32 (L lanes), each lane's slot in the points' slot buffers.
        origins: mi.Point3f (L lanes), its point's origin.
        normals: mi.Vector3f (L lanes), its point's normal.
    """

    owner: np.ndarray
    owner_lanes: object
    slot_lanes: object
    origins: object
    normals: object

    @classmethod
    def of(cls, kept: np.ndarray, slots: int, origins, normals) -> "KeptLanes":
        """The lanes of the ``kept`` (P,) samples stored from the start of each point's ``slots``
        slots, with the points' ``origins`` and ``normals`` (P lanes) gathered."""
        owner, slot = kept_slots(kept, slots)
        lanes = device_arrays.uints(owner)
        return cls(owner, lanes, device_arrays.uints(slot), device_arrays.take(origins, lanes),
                   device_arrays.take(normals, lanes))
