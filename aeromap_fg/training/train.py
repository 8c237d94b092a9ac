"""Training loop, validation and ONNX export of the learned scale-yaw adapter (needs torch).

Reproducible given the config and seed (single-threaded by default; the learning-rate
schedule advances with max(step fraction, wall-time fraction) so a time cap still ends
the cosine schedule, which is the only non-deterministic path and is logged).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import platform
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import yaml

from aeromap_fg.training.data import build_sources, fixed_pairs
from aeromap_fg.training.metrics import scale_yaw_errors
from aeromap_fg.training.pairs import Pair, sample_batch, spec_from

log = logging.getLogger(__name__)


@dataclass
class TrainConfig:
    """Everything that defines a training run (saved next to the exported model)."""

    seed: int = 0  # pairs, weights and validation sets
    steps: int = 4000  # optimiser steps (fewer when max_minutes ends the run)
    batch_size: int = 32  # pairs per step
    lr: float = 2e-3  # peak learning rate (linear warm-up, then cosine to 0)
    weight_decay: float = 1e-4  # AdamW decoupled weight decay
    warmup_steps: int = 150  # steps of the linear learning-rate warm-up
    beta: float = 1.0  # weight of the yaw term beta (1 - cos) against |log-scale error|
    conf_weight: float = 0.1  # weight of the confidence head's loss
    bins_weight: float = 1.0  # yaw-bin cross-entropy (auxiliary head; 0 = the paper's loss only)
    n_bins: int = 72  # yaw bins of the auxiliary head (5 deg each)
    curriculum_frac: float = 0.3  # cross-date share ramps up from curriculum_cross_prob over this fraction
    curriculum_cross_prob: float = 0.3  # cross-date share at step 0
    hidden: int = 256  # width of the fused MLP
    dropout: float = 0.1  # of the fused MLP
    threads: int = 1  # torch threads (1: the run is reproducible)
    max_minutes: float = 45.0  # wall-time cap; the cosine schedule follows the larger of step and time fraction
    val_every: int = 250  # steps between validations (the best one is kept)
    n_val: int = 256  # fixed real cross-date validation pairs (half as many procedural)
    imagery: list[str] = field(default_factory=lambda: ["../shared/data/naip_nd"])  # folders of >= 2 co-registered dates
    val_east_frac: float = 0.3  # eastern share of each real area held out for validation
    procedural_worlds: int = 6  # simulated worlds added to the real imagery
    procedural_weight: float = 0.35  # share of training pairs drawn from them
    procedural_size: int = 1024  # their side, px
    pairs: dict = field(default_factory=dict)  # PairSpec overrides (training.pairs)
    out: str = "aeromap_fg/models/scale_yaw_mnv3s.onnx"  # exported ONNX model
    checkpoint: str = "/tmp/aeromap_fg_adapter_ckpt.pt"  # best weights so far (torch state dict)
    init_checkpoint: str | None = None  # warm start (continue a run with more time or new imagery)
    # checkpoint selection on the validation: "scale+yaw" (median |log s| + median yaw error in
    # rad) or "scale" (when yaw is not trained, beta = bins_weight = 0, its ~90 deg chance
    # error would only add noise to the choice)
    select: str = "scale+yaw"


def to_tensor(images: np.ndarray):
    """(N, H, W, 3) uint8 -> (N, 3, H, W) float32 in [0, 1]."""
    import torch

    return torch.from_numpy(np.ascontiguousarray(images.transpose(0, 3, 1, 2))).float().div_(255.0)


def _stack(pairs: list[Pair]) -> dict[str, np.ndarray]:
    return {
        "uav": np.stack([p.uav for p in pairs]), "tile": np.stack([p.tile for p in pairs]),
        "scale": np.array([p.scale for p in pairs], np.float32), "yaw": np.array([p.yaw_rad for p in pairs], np.float32),
    }


def evaluate(model, pairs: list[Pair], batch: int = 64) -> dict[str, dict[str, float]]:
    """Errors of both yaw heads: {"regression": ..., "bins": ...} (same scale head)."""
    import torch

    from aeromap_fg.training.model import bins_to_yaw

    model.eval()
    data = _stack(pairs)
    ls, cs, yb = [], [], []
    with torch.no_grad():
        for i in range(0, len(pairs), batch):
            l, c, _, prob = model(to_tensor(data["uav"][i : i + batch]), to_tensor(data["tile"][i : i + batch]))
            ls.append(l.numpy())
            cs.append(c.numpy())
            yb.append(bins_to_yaw(prob).numpy())
    l, c, yb = np.concatenate(ls), np.concatenate(cs), np.concatenate(yb)
    model.train()
    return {"regression": scale_yaw_errors(np.exp(l), np.arctan2(c[:, 1], c[:, 0]), data["scale"], data["yaw"]),
            "bins": scale_yaw_errors(np.exp(l), yb, data["scale"], data["yaw"])}


def _score(m: dict[str, float], select: str = "scale+yaw") -> float:
    if select == "scale":
        return m["median_abs_log_scale"]
    return m["median_abs_log_scale"] + math.radians(m["median_yaw_deg"])


def export_onnx(model, path: str | Path, px: int, check_batch: dict[str, np.ndarray] | None = None, yaw_head: str = "regression") -> float:
    """Export (opset 17, dynamic batch; ``yaw_head`` in the metadata) and return max
    |onnxruntime - torch| over all outputs on ``check_batch``."""
    import onnx
    import onnxruntime as ort
    import torch

    model.eval()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    dummy = (torch.rand(2, 3, px, px), torch.rand(2, 3, px, px))
    # the TorchScript exporter (dynamo=False): the dynamo one needs onnxscript, not in [train]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            model, dummy, str(path), opset_version=17, dynamo=False,
            input_names=["uav", "tile"], output_names=["log_scale", "yaw_cs", "confidence", "yaw_prob"],
            dynamic_axes={k: {0: "n"} for k in ("uav", "tile", "log_scale", "yaw_cs", "confidence", "yaw_prob")},
        )
    proto = onnx.load(str(path))
    for key, value in {"aeromap_fg.yaw_head": yaw_head, "aeromap_fg.model": "ScaleYawNet"}.items():
        proto.metadata_props.add(key=key, value=value)
    onnx.save(proto, str(path))
    if check_batch is None:
        return 0.0
    u, t = to_tensor(check_batch["uav"]), to_tensor(check_batch["tile"])
    with torch.no_grad():
        ref = [x.numpy() for x in model(u, t)]
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = sess.run(None, {"uav": u.numpy(), "tile": t.numpy()})
    return float(max(np.abs(a - b).max() for a, b in zip(ref, got)))


def stamp_validation(onnx_path: str | Path, card: dict) -> None:
    """Write the reached validation figures of the chosen head into the ONNX metadata, so the
    adapter can warn at load time when a model is not better than chance."""
    import onnx

    head = card["yaw_head"]
    first = next(iter(card["validation"].values()))[head]
    proto = onnx.load(str(onnx_path))
    keep = [p for p in proto.metadata_props if not p.key.startswith("aeromap_fg.val_")]
    del proto.metadata_props[:]
    proto.metadata_props.extend(keep)
    for key in ("median_abs_log_scale", "median_yaw_deg", "yaw_within_10deg_pct"):
        proto.metadata_props.add(key=f"aeromap_fg.val_{key}", value=f"{first[key]:.4f}")
    onnx.save(proto, str(onnx_path))


def train(cfg: TrainConfig, progress: bool = True) -> dict:
    """Train, keep the best validation checkpoint, export ONNX + its YAML card; returns the card."""
    import torch
    from tqdm import tqdm

    from aeromap_fg.training.model import ScaleYawNet, scale_yaw_loss

    if cfg.select not in ("scale+yaw", "scale"):
        from aeromap_fg.errors import ConfigError

        raise ConfigError(f"select must be 'scale+yaw' or 'scale', got {cfg.select!r}")
    torch.set_num_threads(cfg.threads)
    cv2.setNumThreads(1)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    spec = spec_from(cfg.pairs)
    val_spec = dataclasses.replace(spec, photometric=False)
    t_start = time.time()
    src = build_sources(cfg.imagery, cfg.val_east_frac, cfg.procedural_worlds, cfg.procedural_weight, cfg.seed, procedural_size=cfg.procedural_size)
    val_sets = {}
    if src.val_real:
        val_sets["real_cross_date"] = fixed_pairs(src.val_real, val_spec, cfg.n_val, seed=cfg.seed + 1)
    if src.val_procedural:
        val_sets["procedural"] = fixed_pairs(src.val_procedural, val_spec, cfg.n_val // 2, seed=cfg.seed + 2)
    log.info("data ready in %.1f s: %d training orthophotos, validation %s", time.time() - t_start, len(src.train), {k: len(v) for k, v in val_sets.items()})

    model = ScaleYawNet(cfg.hidden, cfg.dropout, cfg.n_bins)
    if cfg.init_checkpoint:
        if not Path(cfg.init_checkpoint).is_file():
            from aeromap_fg.errors import InputError

            raise InputError(f"init_checkpoint not found: {cfg.init_checkpoint}")
        model.load_state_dict(torch.load(cfg.init_checkpoint))
        log.info("warm start from %s", cfg.init_checkpoint)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    key = next(iter(val_sets))
    best, best_step, best_head, history = None, -1, "regression", []
    t0 = time.time()
    budget_s = cfg.max_minutes * 60
    bar = tqdm(range(cfg.steps), disable=not progress, mininterval=20, desc="train-adapter")
    running = {}
    step = 0
    time_capped = False
    for step in bar:
        frac = max(step / cfg.steps, (time.time() - t0) / budget_s)
        if frac >= 1.0:
            time_capped = True
            break
        lr = cfg.lr * min(1.0, (step + 1) / cfg.warmup_steps) * 0.5 * (1 + math.cos(math.pi * frac))
        for g in opt.param_groups:
            g["lr"] = lr
        step_spec = spec
        if cfg.curriculum_frac > 0 and frac < cfg.curriculum_frac:
            ramp = frac / cfg.curriculum_frac
            step_spec = dataclasses.replace(spec, cross_appearance_prob=cfg.curriculum_cross_prob + ramp * (spec.cross_appearance_prob - cfg.curriculum_cross_prob))
        b = sample_batch(rng, src.train, src.weights, step_spec, cfg.batch_size)
        ls, cs, conf, prob = model(to_tensor(b["uav"]), to_tensor(b["tile"]))
        loss, parts = scale_yaw_loss(ls, cs, conf, torch.from_numpy(b["scale"]), torch.from_numpy(b["yaw"]), cfg.beta, cfg.conf_weight, prob, cfg.bins_weight)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        for k, v in {"loss": float(loss.detach()), **parts}.items():
            running[k] = 0.98 * running.get(k, v) + 0.02 * v
        if (step + 1) % cfg.val_every == 0 or step + 1 == cfg.steps:
            metrics = {k: evaluate(model, v) for k, v in val_sets.items()}
            head = min(metrics[key], key=lambda h: _score(metrics[key][h], cfg.select))
            score = _score(metrics[key][head], cfg.select)
            history.append({"step": step + 1, "minutes": (time.time() - t0) / 60, "lr": lr, "train": dict(running), "val": metrics})
            log.info("step %d (%.1f min) loss %s | val (median |log s|, median yaw deg, %% within 10 deg) %s", step + 1, (time.time() - t0) / 60,
                     {k: round(v, 3) for k, v in running.items()},
                     {f"{k}/{h}": (round(m["median_abs_log_scale"], 3), round(m["median_yaw_deg"], 1), round(m["yaw_within_10deg_pct"], 1)) for k, hm in metrics.items() for h, m in hm.items()})
            if best is None or score < best:
                best, best_step, best_head = score, step + 1, head
                torch.save(model.state_dict(), cfg.checkpoint)
    steps_done = step if time_capped else cfg.steps
    minutes = (time.time() - t0) / 60
    if best is None or (history and history[-1]["step"] != steps_done):
        metrics = {k: evaluate(model, v) for k, v in val_sets.items()}
        head = min(metrics[key], key=lambda h: _score(metrics[key][h], cfg.select))
        score = _score(metrics[key][head], cfg.select)
        history.append({"step": steps_done, "minutes": minutes, "train": dict(running), "val": metrics})
        if best is None or score < best:
            best, best_step, best_head = score, steps_done, head
            torch.save(model.state_dict(), cfg.checkpoint)
    model.load_state_dict(torch.load(cfg.checkpoint))
    final = {k: evaluate(model, v) for k, v in val_sets.items()}
    check = _stack(val_sets[key][:8])
    onnx_diff = export_onnx(model, cfg.out, spec.px, check, best_head)
    card = {
        "model": "ScaleYawNet: Siamese MobileNetV3-Small (torchvision, from scratch), GAP, fusion [g_t, g_sat, |g_t-g_sat|, g_t*g_sat], MLP",
        "onnx": Path(cfg.out).name, "input_px": spec.px, "opset": 17,
        "inputs": "uav, tile: float32 (N, 3, px, px) RGB in [0, 1]; tile north-up",
        "outputs": "log_scale (N,), yaw_cs (N, 2) unit (cos, sin) of yaw clockwise from north, confidence (N,), yaw_prob (N, n_bins) over bins of 360/n_bins deg starting at north",
        "yaw_head": best_head,
        "seed": cfg.seed, "config": dataclasses.asdict(cfg), "pair_spec": dataclasses.asdict(spec),
        "data": {"imagery": [str(p) for p in cfg.imagery], "split": f"eastern {cfg.val_east_frac:.0%} of each real area held out; train part in 8 dihedral variants",
                 "procedural_worlds_train": cfg.procedural_worlds, "procedural_val_world_seed": "10000 + 100*seed"},
        "training": {"steps": steps_done, "best_step": best_step, "minutes": round(minutes, 1), "time_capped": time_capped,
                     "threads": cfg.threads, "torch": torch.__version__, "machine": platform.processor() or platform.machine()},
        "validation": final, "onnx_max_abs_diff_vs_torch": onnx_diff, "history": history,
    }
    stamp_validation(cfg.out, card)
    Path(cfg.out).with_suffix(".yaml").write_text(yaml.safe_dump(json.loads(json.dumps(card)), sort_keys=False))
    log.info("exported %s (onnx vs torch max diff %.2e); validation %s", cfg.out, onnx_diff, final)
    return card
