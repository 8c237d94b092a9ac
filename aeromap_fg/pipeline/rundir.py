"""Re-export of :mod:`aeromap_fg.io.rundir` (run directories are written and read there)."""

from aeromap_fg.io.covariance import write_covariances
from aeromap_fg.io.rundir import copy_run_dir, relpath, write_run_dir, write_run_files

__all__ = ["copy_run_dir", "relpath", "write_covariances", "write_run_dir", "write_run_files"]
