"""The paper's Siamese scale-yaw regressor: shared MobileNetV3-Small encoder, GAP, fused MLP.

Inputs are RGB in [0, 1], (N, 3, H, W), UAV view and north-up map tile of the same size;
outputs log-scale (N,), unit (cos, sin) of the yaw (N, 2) and a confidence in [0, 1] (N,).
The confidence head is an addition to the paper's model: a logistic unit on the detached
hidden layer, trained to predict "yaw within 15 deg and scale within 15 %", so it never
changes the regression (the paper's loss is applied unchanged).
"""

from __future__ import annotations

import torch
import torchvision
from torch import nn

#: Per-channel normalisation applied inside the network (so ONNX takes plain [0, 1] RGB).
MEAN = (0.45, 0.45, 0.40)
STD = (0.22, 0.20, 0.20)
ENCODER_DIM = 576  # channels of mobilenet_v3_small().features


class ScaleYawNet(nn.Module):
    """Siamese MobileNetV3-Small with fusion [g_t, g_sat, |g_t - g_sat|, g_t * g_sat]."""

    def __init__(self, hidden: int = 256, dropout: float = 0.1) -> None:
        super().__init__()
        self.encoder = torchvision.models.mobilenet_v3_small(weights=None).features
        self.fc1 = nn.Linear(4 * ENCODER_DIM, hidden)
        self.act = nn.Hardswish()
        self.drop = nn.Dropout(dropout)
        self.fc2 = nn.Linear(hidden, 3)  # log-scale, cos, sin (unnormalised)
        self.conf = nn.Linear(hidden, 1)
        self.register_buffer("mean", torch.tensor(MEAN).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(STD).view(1, 3, 1, 1))

    def embed(self, x: torch.Tensor) -> torch.Tensor:
        return self.encoder((x - self.mean) / self.std).mean(dim=(2, 3))

    def forward(self, uav: torch.Tensor, tile: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        g = self.embed(torch.cat([uav, tile], dim=0))
        g_t, g_sat = g[: uav.shape[0]], g[uav.shape[0] :]
        z = torch.cat([g_t, g_sat, (g_t - g_sat).abs(), g_t * g_sat], dim=1)
        h = self.drop(self.act(self.fc1(z)))
        out = self.fc2(h)
        log_scale = out[:, 0]
        yaw_cs = out[:, 1:3] / out[:, 1:3].norm(dim=1, keepdim=True).clamp_min(1e-6)
        confidence = torch.sigmoid(self.conf(h.detach()))[:, 0]
        return log_scale, yaw_cs, confidence


def scale_yaw_loss(log_scale: torch.Tensor, yaw_cs: torch.Tensor, confidence: torch.Tensor, scale: torch.Tensor, yaw: torch.Tensor, beta: float = 1.0, conf_weight: float = 0.1) -> tuple[torch.Tensor, dict[str, float]]:
    """The paper's |log s_hat - log s*| + beta (1 - cos(theta_hat - theta*)), plus the confidence BCE."""
    err_log = (log_scale - torch.log(scale)).abs()
    cos_err = yaw_cs[:, 0] * torch.cos(yaw) + yaw_cs[:, 1] * torch.sin(yaw)
    main = err_log.mean() + beta * (1 - cos_err).mean()
    with torch.no_grad():
        good = ((cos_err > torch.cos(torch.tensor(0.2618))) & (err_log < 0.1398)).float()  # 15 deg, 15 %
    bce = nn.functional.binary_cross_entropy(confidence.clamp(1e-6, 1 - 1e-6), good)
    return main + conf_weight * bce, {"log_scale": float(err_log.mean().detach()), "yaw_cos": float((1 - cos_err).mean().detach()), "bce": float(bce.detach())}
