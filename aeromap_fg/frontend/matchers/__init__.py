"""Feature matchers between a UAV frame and a (rectified) map tile, pluggable by name.

Built-ins: ``sift`` (OpenCV RootSIFT), ``aliked-lightglue`` and ``xfeat-lighterglue``
(the ``[learned]`` extra), ``roma`` (RoMa v2, the ``[roma]`` extra and local weights),
``auto``.  Third-party packages add matchers through the entry-point group
``aeromap_fg.matchers`` (a subclass of :class:`Matcher`, or a factory returning one; set
``rotation_invariant = True`` on one whose matches do not depend on the images' relative
rotation, and the localizer skips its yaw check).  Learned matchers import torch only when built.
"""

from __future__ import annotations

from aeromap_fg.frontend.matchers.base import (
    ENTRY_POINT_GROUP,
    Matcher,
    Matches,
    available_matchers,
    make_matcher,
    register_matcher,
)
from aeromap_fg.frontend.matchers import sift as _sift  # noqa: F401  (registers "sift")
from aeromap_fg.frontend.matchers import auto as _auto  # noqa: F401
from aeromap_fg.frontend.matchers import aliked_lightglue as _aliked  # noqa: F401  (torch imported lazily)
from aeromap_fg.frontend.matchers import xfeat_lighterglue as _xfeat  # noqa: F401
from aeromap_fg.frontend.matchers import roma as _roma  # noqa: F401

__all__ = ["ENTRY_POINT_GROUP", "Matcher", "Matches", "available_matchers", "make_matcher", "register_matcher"]
