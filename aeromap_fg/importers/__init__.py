"""Importers: a user's own flight (geotagged photos, drone video + SRT telemetry, a generic CSV) into a flight directory.

Each importer reads the maker's metadata, turns the maker's angle and height conventions
into the project's (``aeromap_fg.importers.conventions``) and writes the flight directory of
``docs/formats.md``; ``docs/byof.md`` walks through them.  The GNSS track is written as
``gnss.csv`` and, as the flight's only reference, as ``gt.tum`` flagged ``reference:
{source: gnss}`` in ``flight.yaml``.
"""

from aeromap_fg.importers.conventions import (
    camera_attitude_from_R_world_camera,
    R_world_body_from_body_attitude,
    R_world_camera_from_camera_attitude,
    body_attitude_from_R_world_body,
    gimbal_rpy_from_rotations,
)

__all__ = [
    "R_world_body_from_body_attitude",
    "R_world_camera_from_camera_attitude",
    "body_attitude_from_R_world_body",
    "camera_attitude_from_R_world_camera",
    "gimbal_rpy_from_rotations",
]
