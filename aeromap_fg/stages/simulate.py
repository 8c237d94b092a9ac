"""Stage ``simulate``: a simulator preset -> site and flight directories (cached by config + seed)."""

from __future__ import annotations

import json
import logging
from pathlib import Path

from aeromap_fg.io.hashing import sha256_json

log = logging.getLogger(__name__)

#: The marker a simulated output directory carries: config hash, seed, what was written.
SIM_MARKER = "simulation.json"


def main(preset, out_dir: str | Path, seed: int = 0, progress: bool = True) -> dict[str, dict[str, Path]]:
    """Simulate a preset (name, YAML path, mapping or SimConfig) into ``out_dir``, unless the
    same configuration and seed are already there.

    Returns ``{"sites": {name: path}, "flights": {name: path}}``.
    """
    from aeromap_fg.config import to_dict
    from aeromap_fg.sim import simulate
    from aeromap_fg.sim.config import SimConfig, load_sim_config, sim_config_from_dict

    out = Path(out_dir)
    if isinstance(preset, SimConfig):
        cfg = preset
    elif isinstance(preset, dict):
        cfg = sim_config_from_dict(preset)
    else:
        cfg = load_sim_config(preset)
    key = sha256_json({"config": to_dict(cfg), "seed": seed})
    marker = out / SIM_MARKER
    if marker.is_file():
        record = json.loads(marker.read_text())
        if record.get("key") == key:
            log.info("reusing the simulated world in %s", out)
            return {kind: {n: out / p for n, p in record[kind].items()} for kind in ("sites", "flights")}
    result = simulate(cfg, out, seed=seed, progress=progress)
    record = {"key": key, "name": cfg.name, "seed": seed,
              "sites": {n: str(Path(p).resolve().relative_to(out.resolve())) for n, p in result.sites.items()},
              "flights": {n: str(Path(p).resolve().relative_to(out.resolve())) for n, p in result.flights.items()}}
    marker.write_text(json.dumps(record, indent=2))
    return {kind: {n: out / p for n, p in record[kind].items()} for kind in ("sites", "flights")}
