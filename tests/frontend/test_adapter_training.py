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


def test_eval_mode_network_matches_the_trained_one_after_a_few_batches():
    """BatchNorm running statistics must follow the batches within ~100 steps: with
    torchvision's momentum 0.01 the eval-mode (= exported ONNX, = validated) network lagged
    far behind the one being trained (held-out median |log s| 0.29 vs 0.20 after 150 steps)."""
    from aeromap_fg.training.model import ScaleYawNet
    from aeromap_fg.training.train import to_tensor

    torch.manual_seed(0)
    b = sample_batch(np.random.default_rng(1), procedural_orthos([2], 256), None, PairSpec(px=64, tile_size_m=(100, 200)), 8)
    u, t = to_tensor(b["uav"]), to_tensor(b["tile"])
    model = ScaleYawNet(hidden=32, dropout=0.0, n_bins=8)
    model.train()
    with torch.no_grad():
        for _ in range(100):
            want = model(u, t)[0]
        model.eval()
        got = model(u, t)[0]
    # the per-pair predictions of both modes agree (momentum 0.01: correlation 0.17, 0.1: 0.94)
    assert np.corrcoef(want.numpy(), got.numpy())[0, 1] > 0.8


def test_sampled_pairs_show_the_tile_content_under_their_labels():
    """Warping the map tile by the pair's labels (scale, yaw, the prior offset) reproduces the
    UAV view (same appearance, no jitter): normalised cross-correlation high, and low for a
    wrong yaw.  A label or sign convention error makes the data unlearnable (flat loss)."""
    import cv2

    from aeromap_fg.training.pairs import Orthophoto, sample_pair

    world = Orthophoto("w", procedural_world(4, 512, 1), ["a"], 4.0)
    spec = PairSpec(px=64, tile_size_m=(250, 400), scale=(0.5, 0.9), photometric=False, max_tilt_deg=2.0)
    rng = np.random.default_rng(3)

    def ncc(a, b, mask):
        a, b = a[mask], b[mask]
        a, b = (a - a.mean()) / (a.std() + 1e-6), (b - b.mean()) / (b.std() + 1e-6)
        return float((a * b).mean())

    right, wrong = [], []
    for _ in range(8):
        p = sample_pair(rng, world, spec, (0, 0))
        px, c = spec.px, (spec.px - 1) / 2
        s_t, s_u = p.tile_size_m / px, p.tile_size_m * p.scale / px
        off = np.asarray(p.meta["prior_offset_m"])  # prior (tile centre) - true centre
        uu, vv = np.meshgrid(np.arange(px), np.arange(px))
        dx, dy = (uu - c) * s_u, -(vv - c) * s_u
        for yaw, out in ((p.yaw_rad, right), (p.yaw_rad + np.pi / 2, wrong)):
            e = dx * np.cos(yaw) + dy * np.sin(yaw) - off[0]
            n = -dx * np.sin(yaw) + dy * np.cos(yaw) - off[1]
            mu, mv = (e / s_t + c).astype(np.float32), (c - n / s_t).astype(np.float32)
            warped = cv2.remap(p.tile.mean(2).astype(np.float32), mu, mv, cv2.INTER_LINEAR)
            mask = (mu >= 0) & (mu <= px - 1) & (mv >= 0) & (mv <= px - 1)
            out.append(ncc(warped, p.uav.mean(2).astype(np.float32), mask))
    assert np.median(right) > 0.8 and np.median(wrong) < 0.5, (right, wrong)


def test_default_pair_jitter_keeps_fine_texture():
    """The default photometric jitter changes colour, not the fine texture the scale cue lives
    in (blur and per-pixel noise, which left the training at chance, are off by default)."""
    import cv2

    from aeromap_fg.training.pairs import photometric_jitter

    img = procedural_world(5, 128, 1)[0]
    spec = PairSpec()

    def detail(x):
        g = x.astype(np.float32).mean(2)
        return float(np.abs(cv2.Laplacian(g, cv2.CV_32F)).mean() / (g.std() + 1e-6))

    base = detail(img)
    rng = np.random.default_rng(0)
    ratios = [detail(photometric_jitter(rng, img, 1.0, spec.blur_prob, spec.pixel_noise)) / base for _ in range(20)]
    assert 0.8 < np.min(ratios) and np.max(ratios) < 1.25, ratios
    noisy = [detail(photometric_jitter(rng, img, 1.0, 1.0, 0.03)) / base for _ in range(20)]
    assert np.ptp(noisy) > 0.3  # the knobs do change it when asked
