"""Shared set-up of the torch-based matchers: CPU only, bounded threads, clear errors."""

from __future__ import annotations

import os

from aeromap_fg.errors import PluginError


def import_torch(extra: str = "learned", num_threads: int | None = None):
    """Import torch (used on the CPU) with a bounded thread count, or raise PluginError.

    Threads: ``num_threads``, else ``$AEROMAP_TORCH_THREADS``, else ``$OMP_NUM_THREADS``,
    else 1 (the front end runs beside other per-frame work; raise it on an idle machine).
    """
    try:
        import torch
    except Exception as exc:  # ImportError, or a broken CUDA wheel raising OSError
        raise PluginError(f"this matcher needs torch: pip install 'aeromap-fg[{extra}]' ({exc})") from None
    threads = num_threads or int(os.environ.get("AEROMAP_TORCH_THREADS") or os.environ.get("OMP_NUM_THREADS") or 1)
    if torch.get_num_threads() != threads:
        torch.set_num_threads(max(1, threads))
    return torch


def image_to_tensor(torch, rgb):
    """(H, W, 3) uint8 -> (1, 3, H, W) float32 in [0, 1] on the CPU."""
    return torch.from_numpy(rgb).permute(2, 0, 1).float().div_(255.0)[None]
