"""RoMa v2 dense matching (package ``romav2``) with weights from a local directory.

RoMa v2 normally downloads its checkpoint and the DINOv3 code through ``torch.hub``;
here nothing is downloaded.  Point ``weights_dir`` (config) or ``$AEROMAP_ROMA_WEIGHTS``
at a directory laid out as a torch-hub cache::

    <dir>/checkpoints/romav2.0.1.pt                        # RoMa v2 release checkpoint
    <dir>/facebookresearch_dinov3_<commit>/hubconf.py      # DINOv3 code at romav2's pinned commit

(i.e. copy ``~/.cache/torch/hub`` from a machine where ``romav2.RoMaV2()`` ran once).
The DINOv3 backbone weights are inside the RoMa checkpoint; only DINOv3's code is needed.
RoMa runs on CUDA when romav2 finds a GPU, else on the CPU (slow: seconds per pair).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from aeromap_fg.errors import PluginError
from aeromap_fg.frontend.matchers._torch import import_torch
from aeromap_fg.frontend.matchers.base import Matcher, Matches, as_rgb, register_matcher

WEIGHTS_ENV = "AEROMAP_ROMA_WEIGHTS"
CHECKPOINT_NAME = "romav2.0.1.pt"


def find_roma_weights(weights_dir: str | os.PathLike | None = None) -> Path:
    """The validated torch-hub style directory holding RoMa v2's checkpoint, or PluginError."""
    raw = weights_dir or os.environ.get(WEIGHTS_ENV)
    if not raw:
        raise PluginError(
            f"roma: no weights directory: set ${WEIGHTS_ENV} or the matcher's weights_dir to a torch-hub "
            f"directory holding checkpoints/{CHECKPOINT_NAME} and the DINOv3 hub code (see aeromap_fg.frontend.matchers.roma)"
        )
    root = Path(raw).expanduser()
    checkpoint = root / "checkpoints" / CHECKPOINT_NAME
    if not checkpoint.is_file():
        raise PluginError(f"roma: checkpoint not found: {checkpoint}")
    if not any(p.is_dir() and (p / "hubconf.py").is_file() for p in root.glob("facebookresearch_dinov3_*")):
        raise PluginError(f"roma: DINOv3 hub code not found under {root} (facebookresearch_dinov3_<commit>/hubconf.py)")
    return root


@register_matcher("roma")
class RomaMatcher(Matcher):
    """RoMa v2 dense warp, sampled to ``num_matches`` balanced correspondences."""

    name = "roma"

    def __init__(self, weights_dir: str | None = None, setting: str = "fast", num_matches: int = 2000, num_threads: int | None = None):
        root = find_roma_weights(weights_dir)
        torch = import_torch("roma", num_threads)
        try:
            import romav2
        except Exception as exc:
            raise PluginError(f"roma needs romav2: pip install 'aeromap-fg[roma]' ({exc})") from None
        previous = torch.hub.get_dir()
        torch.hub.set_dir(str(root))  # load_state_dict_from_url and hub.load find the local copies
        try:
            self.model = romav2.RoMaV2(romav2.RoMaV2.Cfg(setting=setting))
        except Exception as exc:
            raise PluginError(f"roma: could not load RoMa v2 from {root}: {exc}") from None
        finally:
            torch.hub.set_dir(previous)
        self.torch = torch
        self.num_matches = int(num_matches)

    def match(self, uav_rgb: np.ndarray, tile_rgb: np.ndarray) -> Matches:
        a, b = as_rgb(uav_rgb), as_rgb(tile_rgb)
        with self.torch.inference_mode():
            preds = self.model.match(a, b)
            matches, confidence, _, _ = self.model.sample(preds, self.num_matches)
            ka, kb = self.model.to_pixel_coordinates(matches, a.shape[0], a.shape[1], b.shape[0], b.shape[1])
        return Matches(
            ka.cpu().numpy().astype(np.float64),
            kb.cpu().numpy().astype(np.float64),
            np.clip(confidence.float().cpu().numpy().astype(np.float64), 0.0, 1.0),
        )
