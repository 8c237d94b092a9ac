"""Stage ``odometry``: an odometry source by name -> its increments (and a TUM + covariance sidecar).

:func:`open_source` builds any registered source (``ref-odom``, ``file``, ``orb-vo`` or a
plug-in) from keyword options and says what it read; :func:`main` writes its increments.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.io.trajectory import Trajectory
from aeromap_fg.types import OdometryStep

#: The option each built-in cannot do without, and what it is.
REQUIRED = {"ref-odom": ("gt", "the reference trajectory"), "file": ("path", "an odometry trajectory file"),
            "orb-vo": ("flight", "a flight directory")}


@dataclass
class OdometryInput:
    """A built source, the options it was built with (as recorded in run.json), the files it
    read (role -> path, hashed in run.json) and the first absolute pose it knows, if any."""

    name: str
    source: Any
    options: dict
    inputs: dict[str, Path] = field(default_factory=dict)
    first_pose: np.ndarray | None = None

    def steps(self) -> list[OdometryStep]:
        steps = self.source.steps()
        if not steps:
            raise InputError(f"the odometry source {self.name!r} produced no steps")
        return steps


def open_source(name: str, **options: Any) -> OdometryInput:
    """Build the odometry source ``name``; options set to None are left at the source's defaults."""
    from aeromap_fg.odometry import make_odometry

    options = {k: v for k, v in options.items() if v is not None}
    if name in REQUIRED and REQUIRED[name][0] not in options:
        key, what = REQUIRED[name]
        raise InputError(f"odometry {name!r} needs {key} ({what})")
    source = make_odometry(name, **options)
    inputs = {f"odometry:{Path(v).name}": Path(v) for k, v in options.items()
              if k != "gt" and isinstance(v, (str, Path)) and Path(v).is_file()}
    sidecar = getattr(source, "sidecar", None)
    if sidecar is not None:
        inputs[f"odometry:{Path(sidecar).name}"] = Path(sidecar)
    first = getattr(source, "first_pose", None)
    record = {k: (str(v) if isinstance(v, Path) else v) for k, v in options.items() if not isinstance(v, Trajectory)}
    return OdometryInput(name, source, record, inputs, None if first is None else np.asarray(first, float))


def steps(name: str, gt: Trajectory | str | Path | None = None, *, flight: str | Path | None = None, **options: Any) -> list[OdometryStep]:
    """The increments of a source (``ref-odom`` from ``gt``, ``orb-vo`` on ``flight``, ...)."""
    if gt is not None and name == "ref-odom":
        options["gt"] = gt
    if flight is not None and name == "orb-vo":
        options["flight"] = str(flight)
    return open_source(name, **options).steps()


def main(name: str, out: str | Path, **options: Any) -> tuple[Path, Path]:
    """Write the source's increments as TUM (absolute poses from its first pose) + covariance sidecar."""
    from aeromap_fg.odometry import write_odometry

    odo = open_source(name, **options)
    increments = odo.steps()
    reference = getattr(odo.source, "reference", None)
    T0 = reference.poses[0] if reference is not None else odo.first_pose
    if T0 is None:
        raise InputError(f"odometry {name!r} knows no first pose to anchor the TUM file")
    header = f"aeromap-fg odometry {name} " + " ".join(f"{k}={v}" for k, v in odo.options.items())
    return write_odometry(out, increments, np.asarray(T0), header=header)
