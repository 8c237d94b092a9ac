"""Scale-yaw adapters: contract, registry, input errors, Fourier-Mellin accuracy, shipped ONNX model."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from aeromap_fg.errors import ConfigError, InputError, PluginError
from aeromap_fg.frontend import adapters as adapters_pkg
from aeromap_fg.frontend.adapters import AdapterPrior, AdapterResult, ScaleYawAdapter, available_adapters, make_adapter
from aeromap_fg.frontend.adapters.base import prepare_crops
from aeromap_fg.training.metrics import yaw_error_deg
from aeromap_fg.training.pairs import PairSpec, load_naip_years, render_tile, sample_pair
from tests.conftest import shared_path


@pytest.fixture(scope="module")
def naip():
    return load_naip_years(shared_path("naip_nd"))


def _rgb(seed: int, h: int = 64, w: int = 64) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 255, (h, w, 3), dtype=np.uint8)


# ---------------------------------------------------------------- contract and registry


def test_registry_lists_builtins_and_rejects_unknown():
    assert available_adapters()[:3] == ["none", "fourier-mellin", "learned"]
    with pytest.raises(PluginError, match="unknown adapter 'nope'.*fourier-mellin"):
        make_adapter("nope")
    with pytest.raises(ConfigError, match="unknown options \\['bogus'\\]"):
        make_adapter("fourier-mellin", bogus=1)
    with pytest.raises(ConfigError, match="spectrum"):
        make_adapter("fourier-mellin", spectrum="phase")


def test_entry_point_plugin_is_loaded_and_checked(monkeypatch):
    class Fixed(ScaleYawAdapter):
        name = "fixed"

        def __init__(self, yaw: float = 0.5) -> None:
            self.yaw = yaw

        def _estimate(self, uav, tile, prior):
            return AdapterResult(1.5, self.yaw + 2 * math.pi, 2.0)

    eps = [SimpleNamespace(name="fixed", value="x:Fixed", load=lambda: Fixed), SimpleNamespace(name="broken", value="x:int", load=lambda: int)]
    monkeypatch.setattr(adapters_pkg.ADAPTERS, "entry_points", lambda: {ep.name: ep for ep in eps})
    assert "fixed" in available_adapters()
    r = make_adapter("fixed", yaw=0.25).estimate(_rgb(0), _rgb(1))
    # the base class wraps yaw into [0, 2 pi) and clips confidence into [0, 1]
    assert (r.scale, r.yaw_rad, r.confidence) == (1.5, pytest.approx(0.25), 1.0)
    assert r.extras["ms"] >= 0
    with pytest.raises(PluginError, match="not a ScaleYawAdapter"):
        make_adapter("broken")


def test_none_adapter_returns_prior_heading():
    a = make_adapter("none")
    r = a.estimate(_rgb(0), _rgb(1))
    assert (r.scale, r.yaw_rad, r.confidence) == (1.0, 0.0, 0.0)
    r = a.estimate(_rgb(0), _rgb(1), AdapterPrior(heading_rad=-0.5, tile_size_m=400, footprint_m=200))
    assert r.yaw_rad == pytest.approx(2 * math.pi - 0.5) and r.scale == 1.0
    r = make_adapter("none", use_footprint=True).estimate(_rgb(0), _rgb(1), AdapterPrior(tile_size_m=400, footprint_m=200))
    assert r.scale == pytest.approx(0.5)


def test_prior_footprint_from_altitude_and_intrinsics():
    assert AdapterPrior(altitude_agl_m=100, hfov_rad=math.pi / 2).expected_footprint_m() == pytest.approx(200)
    # pinhole: width 1000 px, fx 500 px -> hfov 90 deg
    assert AdapterPrior(altitude_agl_m=50, fx_px=500, image_width_px=1000).expected_footprint_m() == pytest.approx(100)
    assert AdapterPrior(footprint_m=321, altitude_agl_m=1, hfov_rad=1).expected_footprint_m() == 321
    assert AdapterPrior(altitude_agl_m=100).expected_footprint_m() is None
    for bad in ({"altitude_agl_m": -1}, {"hfov_rad": 4.0}, {"tile_size_m": float("nan")}, {"heading_rad": float("inf")}, {"fx_px": "500"}):
        with pytest.raises(InputError, match="AdapterPrior"):
            AdapterPrior(**bad)


def test_input_errors_are_clear():
    a = make_adapter("none")
    with pytest.raises(InputError, match="uav_rgb: expected a numpy array"):
        a.estimate([[1, 2]], _rgb(0))
    with pytest.raises(InputError, match="tile_rgb: expected dtype uint8"):
        a.estimate(_rgb(0), _rgb(0).astype(np.float32))
    with pytest.raises(InputError, match="uav_rgb: expected shape"):
        a.estimate(np.zeros((32, 32, 2), np.uint8), _rgb(0))
    with pytest.raises(InputError, match="too small"):
        a.estimate(np.zeros((8, 64, 3), np.uint8), _rgb(0))
    with pytest.raises(InputError, match="prior: expected an AdapterPrior"):
        a.estimate(_rgb(0), _rgb(1), {"heading_rad": 0})
    fm = make_adapter("fourier-mellin", px=64)
    with pytest.raises(InputError, match="tile_rgb must be square"):
        fm.estimate(_rgb(0), _rgb(1, 64, 80))
    # grey and RGBA inputs are accepted
    r = fm.estimate(_rgb(0)[..., 0], np.dstack([_rgb(1), np.full((64, 64), 255, np.uint8)]))
    assert np.isfinite(r.scale) and 0 <= r.yaw_rad < 2 * math.pi and 0 <= r.confidence <= 1


def test_prepare_crops_scale_bookkeeping():
    uav = np.zeros((300, 400, 3), np.uint8)  # 4:3 landscape
    tile = np.zeros((200, 200, 3), np.uint8)
    # the UAV width sees 600 m, so its centre square sees 450 m; the tile is 1000 m
    c = prepare_crops(uav, tile, AdapterPrior(tile_size_m=1000, footprint_m=600))
    assert c.uav.shape == (300, 300, 3) and c.tile.shape == (90, 90, 3)
    # a crop scale of exactly 1 (UAV square == tile crop) means the UAV width is 600 m: 0.6 of the tile
    assert c.to_contract_scale == pytest.approx(0.6)
    c = prepare_crops(uav, tile, AdapterPrior(tile_size_m=1000, footprint_m=600), use_footprint=False)
    assert c.tile.shape == (200, 200, 3) and c.to_contract_scale == pytest.approx(4 / 3)
    c = prepare_crops(uav, tile, AdapterPrior(footprint_m=600))  # tile size unknown: no crop
    assert c.tile.shape == (200, 200, 3)


# ---------------------------------------------------------------- Fourier-Mellin


@pytest.mark.parametrize("scale,yaw_deg", [(1.0, 0.0), (0.8, 37.0), (1.25, 143.0), (0.9, 251.0), (1.15, 318.0), (0.55, 200.0), (1.8, 75.0)])
def test_fourier_mellin_recovers_scale_and_yaw_same_year(naip, scale, yaw_deg):
    fm = make_adapter("fourier-mellin")
    center, size = (2300.0, 1800.0), 700.0
    tile = render_tile(naip, 2, center, size, 256)
    uav = render_tile(naip, 2, center, size * scale, 256, math.radians(yaw_deg))
    r = fm.estimate(uav, tile, AdapterPrior(tile_size_m=size))
    assert yaw_error_deg(r.yaw_rad, math.radians(yaw_deg)) < 3.0
    assert abs(math.log(r.scale / scale)) < math.log(1.04)
    assert r.confidence > 0.5


def test_fourier_mellin_resolves_the_180_degree_ambiguity(naip):
    """yaw and yaw + 180 deg give the same magnitude spectra; the NCC check must pick the right one."""
    fm = make_adapter("fourier-mellin")
    center, size = (1600.0, 1500.0), 600.0
    tile = render_tile(naip, 3, center, size, 256)
    for yaw_deg in (20.0, 200.0, 110.0, 290.0):
        uav = render_tile(naip, 3, center, size, 256, math.radians(yaw_deg))
        r = fm.estimate(uav, tile, AdapterPrior(tile_size_m=size))
        assert yaw_error_deg(r.yaw_rad, math.radians(yaw_deg)) < 3.0, yaw_deg
        best, other = r.extras["ncc"]
        assert best > 0.5 and best - other > 0.3  # the wrong half-turn correlates poorly
        assert r.confidence == pytest.approx(best)


def test_fourier_mellin_footprint_crop_and_uav_aspect(naip):
    """A tile twice the footprint is cropped first; a 4:3 UAV image's width is the reference."""
    fm = make_adapter("fourier-mellin")
    center, yaw = (2400.0, 1700.0), math.radians(65.0)
    width_m = 640.0
    # the UAV image: 4:3, width 640 m; render its centre band from a square of side 640 m
    full = render_tile(naip, 1, center, width_m, 320, yaw)
    uav = full[40:280]  # 240 x 320 px, height 480 m
    tile = render_tile(naip, 1, center, 1500.0, 300)
    prior = AdapterPrior(tile_size_m=1500.0, altitude_agl_m=300.0, hfov_rad=2 * math.atan(width_m * 1.1 / 600.0))
    r = fm.estimate(uav, tile, prior)  # prior footprint 10 % too large
    assert yaw_error_deg(r.yaw_rad, yaw) < 3.0
    assert r.scale == pytest.approx(width_m / 1500.0, rel=0.04)


# ---------------------------------------------------------------- learned (onnxruntime only)

def _card(learned):
    import yaml

    return yaml.safe_load(learned.model_path.with_suffix(".yaml").read_text())


def test_learned_model_loads_from_package_and_reproduces_its_card(naip):
    """onnxruntime on the regenerated held-out validation pairs gives the errors the training recorded."""
    from aeromap_fg.training.data import fixed_pairs, split_east
    from aeromap_fg.training.metrics import scale_yaw_errors
    from aeromap_fg.training.pairs import spec_from

    learned = make_adapter("learned")
    card = _card(learned)
    assert learned.model_path.parent.name == "models" and learned.px == card["input_px"]
    assert learned.yaw_head == card["yaw_head"]
    cfg = card["config"]
    spec = dataclasses.replace(spec_from(card["pair_spec"]), photometric=False)
    _, val = split_east(naip, cfg["val_east_frac"])
    pairs = fixed_pairs([val], spec, cfg["n_val"], seed=cfg["seed"] + 1)
    s, y, c = learned.predict_crops([p.uav for p in pairs], [p.tile for p in pairs])
    got = scale_yaw_errors(s, y, [p.scale for p in pairs], [p.yaw_rad for p in pairs])
    want = card["validation"]["real_cross_date"][card["yaw_head"]]
    for key in ("median_abs_log_scale", "median_yaw_deg", "yaw_within_10deg_pct"):
        assert got[key] == pytest.approx(want[key], rel=1e-3, abs=1e-3), key
    assert np.all((c >= 0) & (c <= 1))


def _held_out_cross_year(naip, learned, n_rep: int = 20):
    from aeromap_fg.training.data import split_east

    _, val = split_east(naip, 0.3)
    rng = np.random.default_rng(7)
    spec = PairSpec(px=learned.px, photometric=False)
    pairs = [sample_pair(rng, val, spec, (a, b)) for a, b in [(0, 3), (2, 3), (1, 0), (3, 2), (0, 2), (1, 3)] * n_rep]
    return pairs, [learned.estimate(p.uav, p.tile, AdapterPrior(tile_size_m=p.tile_size_m)) for p in pairs]


def test_learned_model_scale_beats_chance_on_held_out_cross_year_pairs(naip):
    """The shipped model's scale on 120 held-out cross-year NAIP pairs (scale 0.5-2 log-uniform):
    measured median |log s| error 0.108 (at 96 px) against 0.336 for the constant guess s = 1."""
    learned = make_adapter("learned", yaw_source="model")  # the network alone
    pairs, res = _held_out_cross_year(naip, learned)
    err = np.abs(np.log([r.scale for r in res]) - np.log([p.scale for p in pairs]))
    const = np.abs(np.log([p.scale for p in pairs]))
    assert np.median(err) < 0.16 and np.median(err) < 0.75 * np.median(const)
    assert learned.scale_informative


@pytest.mark.xfail(strict=True, reason="the shipped model was trained for scale only (beta = 0: in the CPU budget the yaw terms "
                   "stayed at chance and slowed the scale); its yaw is at chance (see aeromap_fg/models/scale_yaw_mnv3s.yaml)")
def test_learned_model_yaw_beats_chance_on_held_out_cross_year_pairs(naip):
    learned = make_adapter("learned", yaw_source="model")
    pairs, res = _held_out_cross_year(naip, learned)
    yaw_err = yaw_error_deg([r.yaw_rad for r in res], [p.yaw_rad for p in pairs])
    # chance: median yaw error 90 deg, 5.6 % within 10 deg
    assert np.median(yaw_err) < 45.0 and np.mean(yaw_err <= 10) > 0.2


def test_learned_informative_flags_follow_chance():
    from aeromap_fg.frontend.adapters.learned import CHANCE_MEDIAN_ABS_LOG_SCALE, informative

    assert CHANCE_MEDIAN_ABS_LOG_SCALE == pytest.approx(0.3466, abs=1e-4)
    assert informative({"yaw_within_10deg_pct": 6.0, "median_abs_log_scale": 0.20}) == (False, True)
    assert informative({"yaw_within_10deg_pct": 30.0, "median_abs_log_scale": 0.33}) == (True, False)
    assert informative({}) == (False, False)


def test_learned_yaw_source_auto_never_returns_the_prior_heading():
    """Issue 12: auto with a yaw head at chance measured nothing and handed the prior heading
    back whenever one was given (the localizer always gave one), so a half-turned metadata
    heading went through unchecked.  Only yaw_source prior, asked for by name, returns it."""
    u, t = _rgb(1, 128, 128), _rgb(2, 128, 128)
    prior = AdapterPrior(heading_rad=7.0, tile_size_m=300.0)
    auto = make_adapter("learned")
    model = make_adapter("learned", yaw_source="model")
    r_model = model.estimate(u, t, prior)
    assert r_model.extras["yaw_source"] == "model"
    if not auto.yaw_informative:  # the shipped model (see its card): Fourier-Mellin's yaw, or none
        r = auto.estimate(u, t, prior)
        assert r.extras["yaw_source"] in ("fourier-mellin", "none") and r.scale == pytest.approx(r_model.scale)
        assert r.yaw_rad != pytest.approx(7.0 - 2 * math.pi)
        if r.extras["yaw_source"] == "none":
            assert r.confidence == 0.0 and r.yaw_rad == 0.0
    by_name = make_adapter("learned", yaw_source="prior").estimate(u, t, prior)
    assert by_name.extras["yaw_source"] == "prior" and by_name.yaw_rad == pytest.approx(7.0 - 2 * math.pi)
    north = make_adapter("learned", yaw_source="prior").estimate(u, t)  # no heading given: north-up, as none
    assert north.extras["yaw_source"] == "north" and north.yaw_rad == 0.0 and north.scale == pytest.approx(r_model.scale)
    with pytest.raises(ConfigError, match="yaw_source"):
        make_adapter("learned", yaw_source="compass")


@pytest.mark.parametrize("scale,yaw_deg", [(0.8, 37.0), (1.25, 143.0), (1.0, 251.0)])
def test_learned_scale_then_fourier_mellin_yaw(naip, scale, yaw_deg):
    """Without an informative yaw head or a prior heading, the model's scale sets the footprint
    and Fourier-Mellin finds the yaw; the scale returned stays the model's."""
    auto, model = make_adapter("learned"), make_adapter("learned", yaw_source="model")
    assert not auto.yaw_informative  # the shipped model (see its card)
    center, size = (2300.0, 1800.0), 700.0
    tile = render_tile(naip, 2, center, size, 256)
    uav = render_tile(naip, 2, center, size * scale, 256, math.radians(yaw_deg))
    prior = AdapterPrior(tile_size_m=size)
    r, m = auto.estimate(uav, tile, prior), model.estimate(uav, tile, prior)
    assert r.extras["yaw_source"] == "fourier-mellin" and r.scale == pytest.approx(m.scale)
    assert abs(math.log(r.scale / scale)) < math.log(1.3)  # the model's error (held-out median 0.11)
    assert yaw_error_deg(r.yaw_rad, math.radians(yaw_deg)) < 3.0 and r.confidence > 0.3
    # a prior heading no longer replaces the measured yaw (issue 12)
    with_heading = auto.estimate(uav, tile, AdapterPrior(tile_size_m=size, heading_rad=1.0))
    assert with_heading.extras["yaw_source"] == "fourier-mellin" and with_heading.yaw_rad == pytest.approx(r.yaw_rad)
    with pytest.raises(ConfigError, match="fm_scale_tolerance"):
        make_adapter("learned", fm_scale_tolerance=0.9)


def test_learned_batch_equals_single_and_bad_model_path(tmp_path):
    learned = make_adapter("learned", yaw_source="model")
    u, t = [_rgb(i, 128, 128) for i in range(3)], [_rgb(10 + i, 128, 128) for i in range(3)]
    s, y, c = learned.predict_crops(u, t)
    r = learned.estimate(u[1], t[1])
    assert r.scale == pytest.approx(s[1], rel=1e-5) and r.yaw_rad == pytest.approx(y[1], abs=1e-5)
    with pytest.raises(ConfigError, match="model file not found"):
        make_adapter("learned", model_path=tmp_path / "missing.onnx")
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(ConfigError, match="cannot load ONNX model"):
        make_adapter("learned", model_path=bad)
    with pytest.raises(InputError, match="3 UAV images but 2 tiles"):
        learned.predict_crops(u, t[:2])


def test_learned_adapter_does_not_import_torch():
    import subprocess
    import sys

    code = ("import sys, numpy as np; from aeromap_fg.frontend.adapters import make_adapter; "
            "a = make_adapter('learned'); a.estimate(np.zeros((64, 64, 3), np.uint8), np.zeros((64, 64, 3), np.uint8)); "
            "print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"
