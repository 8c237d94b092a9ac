"""Map priors on one local frame: the site directory, its grid, DEM lifting and map tiles.

``load_site(path)`` reads a site directory; ``write_site(...)`` writes one;
``build_site(...)`` (``aeromap_fg.site.build``) makes one from real GeoTIFFs and footprints.
"""

from aeromap_fg.geo.frame import SiteFrame
from aeromap_fg.geo.vertical import VerticalDatum
from aeromap_fg.site.directory import LAYER_FILES, Site, load_site, write_site
from aeromap_fg.site.grid import MapGrid
from aeromap_fg.site.tile import MapTile, tile_to_ground_matrix

__all__ = [
    "LAYER_FILES",
    "MapGrid",
    "MapTile",
    "Site",
    "SiteFrame",
    "VerticalDatum",
    "load_site",
    "tile_to_ground_matrix",
    "write_site",
]


def build_site(*args, **kwargs):
    """Build a site directory from real map priors; see ``aeromap_fg.site.build.build_site``."""
    from aeromap_fg.site.build import build_site as _build

    return _build(*args, **kwargs)
