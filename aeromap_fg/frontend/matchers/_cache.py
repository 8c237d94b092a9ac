"""The UAV image's features kept between ``match`` calls on the same frame.

The localizer matches one UAV frame against several tiles (search tiles, yaw-check turns);
only the tile changes, so a matcher recomputes nothing for the frame it has just seen.
"""

from __future__ import annotations

import hashlib
from typing import Any, Callable

import numpy as np


class LastImageCache:
    """Features of the last image seen, keyed by its shape, dtype and a hash of its bytes."""

    def __init__(self) -> None:
        self._key: tuple | None = None
        self._value: Any = None
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(image: np.ndarray) -> tuple:
        image = np.ascontiguousarray(image)
        # blake2b of a 640 x 480 RGB image costs about 1 ms, a feature extraction 50-1000 ms
        return image.shape, image.dtype.str, hashlib.blake2b(memoryview(image).cast("B"), digest_size=16).digest()

    def get(self, image: np.ndarray, compute: Callable[[np.ndarray], Any]) -> Any:
        key = self.key(image)
        if key == self._key:
            self.hits += 1
            return self._value
        self.misses += 1
        self._key, self._value = None, None  # never keep a stale value if compute raises
        value = compute(image)
        self._key, self._value = key, value
        return value
