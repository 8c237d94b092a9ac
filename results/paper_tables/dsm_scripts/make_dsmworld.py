"""A view of the cached dense-core world with the simulator's degraded DSM added (symlinks; the cache is untouched)."""
import os, yaml, numpy as np, rasterio
from pathlib import Path
from aeromap_fg.sim.simulate import stream_seed
from aeromap_fg.sim.surface import degraded_dsm, DSM_CELL_M, DSM_NOISE_M
src = Path("/work/main/runs/paper_online/world").resolve()
dst = Path("/tmp/h4/dsmworld")
site_src, site_dst = src / "sites/t3d_dense_core", dst / "sites/t3d_dense_core"
for f in site_src.iterdir():
    if f.name != "site.yaml" and not (site_dst / f.name).exists():
        os.symlink(f, site_dst / f.name)
for fl in (src / "flights").iterdir():
    if not (dst / "flights" / fl.name).exists():
        os.symlink(fl, dst / "flights" / fl.name)  # flight.yaml names ../../sites/t3d_dense_core: resolves inside dst? no: symlinked dir resolves in src
meta = yaml.safe_load((site_src / "site.yaml").read_text())
with rasterio.open(site_src / "truth/dsm.tif") as s:
    truth = s.read(1); prof = s.profile
dsm = degraded_dsm(truth, float(meta["gsd_m"]), np.random.default_rng(stream_seed(int(meta["provenance"]["seed"]), "dsm", meta["name"])))
prof.update(dtype="float32", nodata=float("nan"), predictor=3)
with rasterio.open(site_dst / "dsm.tif", "w", **prof) as d:
    d.write(dsm, 1)
meta["layers"]["dsm"] = "dsm.tif"
meta["provenance"]["dsm"] = f"added by /tmp/h4/make_dsmworld.py: truth averaged over {DSM_CELL_M} m, N(0, {DSM_NOISE_M} m)"
(site_dst / "site.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
print("rms diff vs truth", float(np.sqrt(np.nanmean((dsm - truth) ** 2))))
