"""sim.gap: the texture measure and its command line."""

from __future__ import annotations

import numpy as np

from aeromap_fg.sim.gap import main, texture_energy


def test_texture_energy_sees_fine_texture_not_smooth_ramps():
    rng = np.random.default_rng(0)
    ramp = np.tile(np.linspace(0, 255, 256, dtype=np.float32), (256, 1))
    noisy = ramp + rng.normal(0, 4.0, ramp.shape).astype(np.float32)
    assert texture_energy(ramp) < 0.01
    # white noise of sigma 4 keeps about 1 - 1/(4 pi) of its variance 16 in the sigma-1 high-pass
    assert 10.0 < texture_energy(noisy) < 16.0


def test_gap_cli_on_tiny_and_bad_input(tiny_sim, capsys, tmp_path):
    assert main([str(tiny_sim.flights["tiny_flight"]), "--every", "4"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out[0] == "file,gsd_m,frame_energy,map_energy,ratio" and out[-1].startswith("# 2 frames")
    # tiny has no fine detail: frames and map carry alike texture (the gap the lowalt preset adds)
    ratios = [float(line.split(",")[-1]) for line in out[1:-1]]
    assert all(0.2 < r < 3.0 for r in ratios), ratios
    assert main([str(tiny_sim.flights["tiny_flight"]), "--every", "4", "--sift-gsd", "0.5"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out[0].endswith(",sift_matches,sift_correct") and out[-1].startswith("# plain SIFT at 0.5 m/px")
    correct = [int(line.split(",")[-1]) for line in out[1:-2]]
    assert max(correct) > 0  # tiny's frames and map view share features
    assert main([str(tmp_path / "nothing")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("aeromap_fg.sim.gap: error:")
