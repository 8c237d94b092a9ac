"""A UAV frame's features kept between ``match`` calls on the same frame.

The localizer matches one UAV frame against several tiles (search tiles) and turns it by
quarter turns (the yaw check): only the tile changes between most calls, so a matcher
recomputes nothing for an image among the last few it has seen (one per turn).
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from typing import Any, Callable

import numpy as np


class LastImageCache:
    """Features of the last ``capacity`` images seen, keyed by shape, dtype and a hash of the bytes."""

    def __init__(self, capacity: int = 1) -> None:
        self.capacity = max(1, int(capacity))
        self._values: OrderedDict = OrderedDict()
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(image: np.ndarray) -> tuple:
        image = np.ascontiguousarray(image)
        # blake2b of a 640 x 480 RGB image costs about 1 ms, a feature extraction 50-1000 ms
        return image.shape, image.dtype.str, hashlib.blake2b(memoryview(image).cast("B"), digest_size=16).digest()

    def get(self, image: np.ndarray, compute: Callable[[np.ndarray], Any], tag: Any = None) -> Any:
        """``compute(image)``, kept under the image and ``tag`` (what else the value depends on)."""
        key = (*self.key(image), tag)
        if key in self._values:
            self.hits += 1
            self._values.move_to_end(key)
            return self._values[key]
        self.misses += 1
        value = compute(image)  # nothing is stored if compute raises
        self._values[key] = value
        while len(self._values) > self.capacity:
            self._values.popitem(last=False)
        return value
