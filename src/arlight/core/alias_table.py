"""Walker's alias method: draw one of K outcomes in proportion to their weights in constant time,
two gathers a draw on the device (Vose's construction of the table, as in PBRT v4's
``AliasTable``). A binary search over the cumulative weights (``mi.DiscreteDistribution``) takes
log2 K dependent gathers instead."""

from __future__ import annotations

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi


class AliasTable:
    """K outcomes with non-negative ``weights`` (K,), their sum positive. Slot i keeps outcome i
    with ``probability[i]`` and gives ``alias[i]`` otherwise; a draw picks a slot uniformly.
    The tables are on the host ((K,) float64 and int64) and on the device (``device_probability``
    mi.Float, ``device_alias`` mi.UInt32)."""

    def __init__(self, weights: np.ndarray) -> None:
        weights = np.asarray(weights, np.float64)
        if weights.ndim != 1 or len(weights) == 0:
            raise ValueError(f"an alias table needs a 1D array of weights, not shape {weights.shape}")
        if not np.all(np.isfinite(weights)) or np.any(weights < 0) or weights.sum() <= 0:
            raise ValueError("an alias table needs finite, non-negative weights with a positive sum")
        count = len(weights)
        scaled = (weights * (count / weights.sum())).tolist()  # Python floats: the loop is per element
        probability, alias = [1.0] * count, list(range(count))
        small = [i for i, s in enumerate(scaled) if s < 1.0]
        large = [i for i, s in enumerate(scaled) if s >= 1.0]
        while small and large:
            below, above = small.pop(), large.pop()
            probability[below], alias[below] = scaled[below], above
            scaled[above] -= 1.0 - scaled[below]
            (small if scaled[above] < 1.0 else large).append(above)
        # what is left over is 1 up to rounding: those slots keep their own outcome
        self.probability, self.alias = np.asarray(probability), np.asarray(alias, np.int64)
        self.device_probability = device_arrays.floats(self.probability)
        self.device_alias = device_arrays.uints(self.alias)

    def __len__(self) -> int:
        return len(self.probability)

    def pmf(self) -> np.ndarray:
        """The probability of each outcome that the table draws with: (K,) float64."""
        count = len(self)
        pmf = self.probability / count
        np.add.at(pmf, self.alias, (1.0 - self.probability) / count)
        return pmf

    def sample(self, bits):
        """One outcome (mi.UInt32) per lane of uniform 32-bit integers ``bits`` (mi.UInt32): the
        high part of bits x K picks the slot, the low part decides between it and its alias, so
        the choice within the slot keeps 32 bits (a float32 u x K leaves it K x 2^-24 steps)."""
        count = len(self)
        slot = dr.mul_hi(bits, mi.UInt32(count))
        within = mi.Float(bits * mi.UInt32(count)) * (1.0 / 4294967296.0)  # low 32 bits of bits x K, in [0, 1]
        keep = within < dr.gather(mi.Float, self.device_probability, slot)
        return dr.select(keep, slot, dr.gather(mi.UInt32, self.device_alias, slot))
