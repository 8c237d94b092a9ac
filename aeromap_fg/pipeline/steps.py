"""Former home of the stage functions, kept so existing imports keep working.

The stages live in :mod:`aeromap_fg.stages` (one module each, one entry point each);
import from there.
"""

from aeromap_fg.stages.fuse import initial_estimate, update_record
from aeromap_fg.stages.fuse import main as fuse_main
from aeromap_fg.stages.localize import frontend_config, localize_flight, with_latency
from aeromap_fg.stages.localize import main as localize_to_csv
from aeromap_fg.stages.odometry import steps as odometry_steps
from aeromap_fg.stages.simulate import SIM_MARKER
from aeromap_fg.stages.simulate import main as simulate_world


def fuse_run(label, estimator_name, backend, measurements_csv, steps, gt_path, out_dir, **kwargs):
    """``stages.fuse.main`` with the old positional order (label first, reference required)."""
    return fuse_main(estimator_name, measurements_csv, steps, out_dir, backend=backend, gt_path=gt_path, label=label, **kwargs)


__all__ = ["SIM_MARKER", "frontend_config", "fuse_run", "initial_estimate", "localize_flight", "localize_to_csv",
           "odometry_steps", "simulate_world", "update_record", "with_latency"]
