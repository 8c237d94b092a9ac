"""The paper's Siamese scale-yaw regressor: shared MobileNetV3-Small encoder, GAP, fused MLP.

Inputs are RGB in [0, 1], (N, 3, H, W), UAV view and north-up map tile of the same size;
outputs log-scale (N,), unit (cos, sin) of the yaw (N, 2) -- the paper's heads, trained
with the paper's loss -- plus two additions on the same hidden layer:

* ``yaw_prob`` (N, n_bins): a softmax over yaw bins, trained with cross-entropy against a
  wrapped-Gaussian target.  Why: north-aligned field grids make yaw ambiguous modulo
  90 deg for many tiles; the (cos, sin) regression's optimum under such ambiguity is the
  zero vector, so it gets no usable gradient early in training (measured here: no
  progress in 1000 steps), while the bin distribution can hold the four modes and
  sharpen to one as the features learn to break the tie.  The adapter uses the head the
  validation preferred (stored in the ONNX metadata).
* ``confidence`` (N,): a logistic unit on the detached hidden layer predicting "yaw
  within 15 deg and scale within 15 %"; it never changes the regression.
"""

from __future__ import annotations

import torch
import torchvision
from torch import nn

#: Per-channel normalisation applied inside the network (so ONNX takes plain [0, 1] RGB).
MEAN = (0.45, 0.45, 0.40)
STD = (0.22, 0.20, 0.20)
ENCODER_DIM = 576  # channels of mobilenet_v3_small().features
BN_MOMENTUM = 0.1


class ScaleYawNet(nn.Module):
    """Siamese MobileNetV3-Small with fusion [g_t, g_sat, |g_t - g_sat|, g_t * g_sat]."""

    def __init__(self, hidden: int = 256, dropout: float = 0.1, n_bins: int = 72) -> None:
        super().__init__()
        self.encoder = torchvision.models.mobilenet_v3_small(weights=None).features
        # torchvision builds MobileNetV3 with BatchNorm momentum 0.01 (tuned for long ImageNet
        # runs).  Trained from scratch for a few thousand steps, the running statistics then
        # lag the fast-changing weights, so the eval-mode (and ONNX) network is far worse than
        # the one being trained (docs/experiments.md, "BatchNorm momentum").  PyTorch's default
        # 0.1 tracks them.
        for mod in self.encoder.modules():
            if isinstance(mod, nn.BatchNorm2d):
                mod.momentum = BN_MOMENTUM
        self.fc1 = nn.Linear(4 * ENCODER_DIM, hidden)
        self.act = nn.Hardswish()
        self.drop = nn.Dropout(dropout)
        self.fc2 = nn.Linear(hidden, 3)  # log-scale, cos, sin (unnormalised)
        self.conf = nn.Linear(hidden, 1)
        self.yaw_bins = nn.Linear(hidden, n_bins)
        self.n_bins = n_bins
        self.register_buffer("mean", torch.tensor(MEAN).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(STD).view(1, 3, 1, 1))

    def embed(self, x: torch.Tensor) -> torch.Tensor:
        return self.encoder((x - self.mean) / self.std).mean(dim=(2, 3))

    def forward(self, uav: torch.Tensor, tile: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        g = self.embed(torch.cat([uav, tile], dim=0))
        g_t, g_sat = g[: uav.shape[0]], g[uav.shape[0] :]
        z = torch.cat([g_t, g_sat, (g_t - g_sat).abs(), g_t * g_sat], dim=1)
        h = self.drop(self.act(self.fc1(z)))
        out = self.fc2(h)
        log_scale = out[:, 0]
        yaw_cs = out[:, 1:3] / out[:, 1:3].norm(dim=1, keepdim=True).clamp_min(1e-6)
        confidence = torch.sigmoid(self.conf(h.detach()))[:, 0]
        yaw_prob = torch.softmax(self.yaw_bins(h), dim=1)
        return log_scale, yaw_cs, confidence, yaw_prob


def bins_to_yaw(yaw_prob: torch.Tensor) -> torch.Tensor:
    """Yaw (rad) of the strongest bin, refined by the circular mean of it and its 2 neighbours each side."""
    n = yaw_prob.shape[1]
    centres = (torch.arange(n, dtype=yaw_prob.dtype) + 0.5) * (2 * torch.pi / n)
    k = yaw_prob.argmax(dim=1, keepdim=True)
    idx = (k + torch.arange(-2, 3).view(1, -1)) % n
    w = torch.gather(yaw_prob, 1, idx)
    ang = centres[idx]
    return torch.atan2((w * torch.sin(ang)).sum(1), (w * torch.cos(ang)).sum(1)) % (2 * torch.pi)


def scale_yaw_loss(log_scale: torch.Tensor, yaw_cs: torch.Tensor, confidence: torch.Tensor, scale: torch.Tensor, yaw: torch.Tensor, beta: float = 1.0, conf_weight: float = 0.1, yaw_prob: torch.Tensor | None = None, bins_weight: float = 0.0, bin_sigma_deg: float = 5.0) -> tuple[torch.Tensor, dict[str, float]]:
    """The paper's |log s_hat - log s*| + beta (1 - cos(theta_hat - theta*)), plus the confidence
    BCE and (bins_weight > 0) the yaw-bin cross-entropy against a wrapped Gaussian of bin_sigma_deg."""
    err_log = (log_scale - torch.log(scale)).abs()
    cos_err = yaw_cs[:, 0] * torch.cos(yaw) + yaw_cs[:, 1] * torch.sin(yaw)
    main = err_log.mean() + beta * (1 - cos_err).mean()
    parts = {"log_scale": float(err_log.mean().detach()), "yaw_cos": float((1 - cos_err).mean().detach())}
    yaw_ok = cos_err
    if yaw_prob is not None and bins_weight > 0:
        n = yaw_prob.shape[1]
        centres = (torch.arange(n, dtype=yaw.dtype) + 0.5) * (2 * torch.pi / n)
        d = torch.atan2(torch.sin(centres[None, :] - yaw[:, None]), torch.cos(centres[None, :] - yaw[:, None]))
        target = torch.exp(-0.5 * (d / torch.deg2rad(torch.tensor(bin_sigma_deg))) ** 2)
        target = target / target.sum(1, keepdim=True)
        ce = -(target * torch.log(yaw_prob.clamp_min(1e-8))).sum(1).mean()
        main = main + bins_weight * ce
        parts["yaw_ce"] = float(ce.detach())
        with torch.no_grad():
            yb = bins_to_yaw(yaw_prob)
            yaw_ok = torch.cos(yb - yaw)
    with torch.no_grad():
        good = ((yaw_ok > torch.cos(torch.tensor(0.2618))) & (err_log < 0.1398)).float()  # 15 deg, 15 %
    bce = nn.functional.binary_cross_entropy(confidence.clamp(1e-6, 1 - 1e-6), good)
    parts["bce"] = float(bce.detach())
    return main + conf_weight * bce, parts
