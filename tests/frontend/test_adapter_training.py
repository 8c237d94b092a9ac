"""Adapter training: a two-step smoke run, ONNX export equal to torch, the adapter reading it (needs torch)."""

from __future__ import annotations

import numpy as np
import pytest

from aeromap_fg.errors import ConfigError
from aeromap_fg.training.data import procedural_orthos
from aeromap_fg.training.pairs import PairSpec, sample_batch, spec_from
from aeromap_fg.training.procedural import procedural_world

torch = pytest.importorskip("torch", reason="adapter training needs the [train] extra (torch)")
pytest.importorskip("onnx", reason="ONNX export needs the [train] extra (onnx)")


def test_pair_labels_follow_the_tile_contract():
    """A UAV view rendered with zero tilt and no offset equals site.tile(..., yaw, scale) of the map."""
    from aeromap_fg.training.pairs import Orthophoto, render_tile, render_uav, uav_homography

    world = Orthophoto("w", procedural_world(3, 256, 1), ["a"], 4.0)
    c, size, scale, yaw = (512.0, 512.0), 200.0, 1.3, 2.2
    tile = render_tile(world, 0, c, size * scale, 64, yaw)
    uav = render_uav(world, 0, uav_homography(c, size * scale, yaw, np.deg2rad(70), 0.0, 0.0, 64), 64, size * scale)
    assert np.abs(tile.astype(int) - uav.astype(int)).mean() < 1.0


def test_training_smoke_two_steps_and_onnx_matches_torch(tmp_path):
    from aeromap_fg.frontend.adapters import make_adapter
    from aeromap_fg.training.model import ScaleYawNet, bins_to_yaw
    from aeromap_fg.training.train import TrainConfig, to_tensor, train

    out = tmp_path / "tiny.onnx"
    cfg = TrainConfig(steps=2, batch_size=2, val_every=1, n_val=4, imagery=[], procedural_worlds=1, procedural_size=256,
                      pairs={"px": 64, "tile_size_m": [100, 200]}, out=str(out), checkpoint=str(tmp_path / "c.pt"), hidden=32)
    card = train(cfg, progress=False)
    assert out.is_file() and out.with_suffix(".yaml").is_file()
    assert card["training"]["steps"] == 2 and len(card["history"]) == 2
    assert card["onnx_max_abs_diff_vs_torch"] < 1e-4
    assert card["yaw_head"] in ("regression", "bins")
    for head in ("regression", "bins"):
        assert set(card["validation"]["procedural"][head]) >= {"median_abs_log_scale", "median_yaw_deg", "yaw_within_10deg_pct"}

    # the onnxruntime adapter reproduces the torch model end to end (same crops, same resizing)
    model = ScaleYawNet(hidden=32, n_bins=cfg.n_bins)
    model.load_state_dict(torch.load(cfg.checkpoint))
    model.eval()
    adapter = make_adapter("learned", model_path=out)
    assert adapter.px == 64 and adapter.yaw_head == card["yaw_head"]
    b = sample_batch(np.random.default_rng(0), procedural_orthos([5], 256), None, PairSpec(px=64, tile_size_m=(100, 200)), 3)
    with torch.no_grad():
        ls, cs, conf, prob = model(to_tensor(b["uav"]), to_tensor(b["tile"]))
    for head in ("regression", "bins"):
        s, y, c = make_adapter("learned", model_path=out, yaw_head=head).predict_crops(list(b["uav"]), list(b["tile"]))
        want = np.arctan2(cs.numpy()[:, 1], cs.numpy()[:, 0]) if head == "regression" else bins_to_yaw(prob).numpy()
        np.testing.assert_allclose(s, np.exp(ls.numpy()), rtol=1e-4)
        np.testing.assert_allclose(np.cos(y), np.cos(want), atol=1e-4)
        np.testing.assert_allclose(np.sin(y), np.sin(want), atol=1e-4)
        np.testing.assert_allclose(c, conf.numpy(), atol=1e-5)


def test_loss_is_zero_at_the_truth_and_config_rejects_unknown_keys():
    from aeromap_fg.training.model import bins_to_yaw, scale_yaw_loss

    s = torch.tensor([0.5, 1.7])
    yaw = torch.tensor([0.3, 4.0])
    cs = torch.stack([torch.cos(yaw), torch.sin(yaw)], 1)
    loss, parts = scale_yaw_loss(torch.log(s), cs, torch.tensor([1.0, 1.0]), s, yaw, conf_weight=0.0)
    assert float(loss) == pytest.approx(0.0, abs=1e-6)
    # the yaw-bin head: a distribution peaked at the truth decodes to it and beats a flat one
    n = 72
    centres = (torch.arange(n) + 0.5) * (2 * torch.pi / n)
    peaked = torch.softmax(20 * torch.cos(centres[None, :] - yaw[:, None]), dim=1)
    flat = torch.full((2, n), 1.0 / n)
    np.testing.assert_allclose(np.cos(bins_to_yaw(peaked).numpy() - yaw.numpy()), 1.0, atol=1e-3)
    lp, pp = scale_yaw_loss(torch.log(s), cs, torch.ones(2), s, yaw, conf_weight=0.0, yaw_prob=peaked, bins_weight=1.0)
    lf, pf = scale_yaw_loss(torch.log(s), cs, torch.ones(2), s, yaw, conf_weight=0.0, yaw_prob=flat, bins_weight=1.0)
    assert pp["yaw_ce"] < pf["yaw_ce"] and float(lp) < float(lf)
    loss, _ = scale_yaw_loss(torch.log(s) + 0.1, -cs, torch.tensor([0.5, 0.5]), s, yaw, beta=2.0, conf_weight=0.0)
    assert float(loss) == pytest.approx(0.1 + 2.0 * 2.0, abs=1e-5)  # |dlog| + beta (1 - cos pi)
    with pytest.raises(ConfigError, match="unknown keys"):
        spec_from({"pxx": 3})
