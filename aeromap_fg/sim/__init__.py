"""Synthetic worlds and UAV flights with exact ground truth (the embedded default data set).

``simulate(config, out_dir, seed)`` writes procedural sites (``OUT/sites/NAME``: satellite-like
orthophoto, bare-earth DEM, incomplete OSM layer, plus the simulator's truth) and flights over
them (``OUT/flights/NAME``: ray-cast camera frames from a second appearance, depth, ground
truth at 30 Hz, GNSS). Presets: ``configs/sim/{tiny,default,terra3d}.yaml``.
"""

from aeromap_fg.sim.config import SimConfig, load_sim_config, sim_config_from_dict
from aeromap_fg.sim.simulate import SimulationResult, make_camera, simulate

__all__ = ["SimConfig", "SimulationResult", "load_sim_config", "make_camera", "sim_config_from_dict", "simulate"]
