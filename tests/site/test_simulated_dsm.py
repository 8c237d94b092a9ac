"""The simulator's surface model (``dsm.tif``): the truth degraded like a real product, never the truth."""

from __future__ import annotations

import numpy as np
import rasterio

from aeromap_fg.sim.surface import degraded_dsm
from aeromap_fg.site import load_site


def test_degraded_dsm_is_coarser_and_noisy_but_unbiased():
    truth = np.full((200, 300), 100.0, np.float32)
    truth[50:90, 60:140] = 130.0  # a 30 m box
    out = degraded_dsm(truth, 0.5, np.random.default_rng(0), cell_m=1.0, noise_m=0.3)
    assert out.shape == truth.shape and out.dtype == np.float32
    flat = out[150:, 200:]  # open ground: the noise, averaged over 2x2 pixels per cell
    assert abs(flat.mean() - 100.0) < 0.05 and 0.15 < flat.std() < 0.35
    assert abs(np.median(out[55:85, 65:135]) - 130.0) < 0.1  # roof interior
    edge = out[49:51, 70:130]  # the roof edge blurs over a cell
    assert (edge > 101.0).any() and (edge < 129.0).any()
    again = degraded_dsm(truth, 0.5, np.random.default_rng(0), cell_m=1.0, noise_m=0.3)
    assert np.array_equal(out, again)


def test_the_simulator_writes_a_degraded_dsm(tiny_simulation):
    site_dir = next((tiny_simulation / "sites").iterdir())
    site = load_site(site_dir)
    assert site.has_dsm and "true DSM averaged" in site.provenance["dsm"]
    with rasterio.open(site_dir / "truth" / "dsm.tif") as src:
        truth = src.read(1)
    diff = site.dsm - truth
    assert not np.array_equal(site.dsm, truth)
    assert abs(np.median(diff)) < 0.1 and 0.1 < np.median(np.abs(diff)) < 1.0
