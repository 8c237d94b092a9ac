"""The ``learned`` adapter: the paper's Siamese MobileNetV3-Small regressor, run with onnxruntime.

The network (``aeromap_fg.training.model``) was trained from scratch on synthetic pairs
(``aeromap-fg train-adapter``); the shipped ONNX file and its card (training config,
seed, data, reached validation errors) live in ``aeromap_fg/models``.  No torch here.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from aeromap_fg.errors import ConfigError, InputError, PluginError
from aeromap_fg.frontend.adapters.base import AdapterPrior, AdapterResult, ScaleYawAdapter, prepare_crops, resize_square

#: The model shipped with the package.
DEFAULT_MODEL = Path(__file__).resolve().parents[2] / "models" / "scale_yaw_mnv3s.onnx"


class LearnedAdapter(ScaleYawAdapter):
    """ONNX scale-yaw regressor.

    model_path: .onnx file (default: the shipped model); threads: onnxruntime intra-op
    threads (1 keeps it predictable next to the matcher); use_footprint: crop the tile
    to the prior's expected footprint first (the model was trained on scales 0.5-2 around
    the tile it is given).
    """

    name = "learned"

    def __init__(self, model_path: str | Path | None = None, threads: int = 1, use_footprint: bool = True) -> None:
        try:
            import onnxruntime as ort
        except ImportError as exc:  # onnxruntime is a core dependency; say so if it is broken
            raise PluginError(f"the learned adapter needs onnxruntime: {exc}") from None
        path = Path(model_path) if model_path is not None else DEFAULT_MODEL
        if not path.is_file():
            raise ConfigError(f"learned adapter: model file not found: {path}")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = int(threads)
        opts.inter_op_num_threads = 1
        try:
            self._sess = ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # corrupt / foreign file
            raise ConfigError(f"learned adapter: cannot load ONNX model {path}: {exc}") from None
        inputs = {i.name: i.shape for i in self._sess.get_inputs()}
        if set(inputs) != {"uav", "tile"}:
            raise ConfigError(f"learned adapter: {path} is not a scale-yaw model (inputs {sorted(inputs)}, want uav, tile)")
        shape = inputs["uav"]
        if not (isinstance(shape[2], int) and shape[2] == shape[3]):
            raise ConfigError(f"learned adapter: {path} must have a fixed square input size, got {shape}")
        self.px = int(shape[2])
        self.model_path = path
        self.use_footprint = bool(use_footprint)

    def _blob(self, images: list[np.ndarray]) -> np.ndarray:
        return np.stack([resize_square(im, self.px) for im in images]).transpose(0, 3, 1, 2).astype(np.float32) / 255.0

    def predict_crops(self, uav_squares: list[np.ndarray], tiles: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Batch inference on already-cropped squares: (crop scale, yaw rad, confidence) arrays."""
        if len(uav_squares) != len(tiles):
            raise InputError(f"predict_crops: {len(uav_squares)} UAV images but {len(tiles)} tiles")
        log_s, cs, conf = self._sess.run(None, {"uav": self._blob(uav_squares), "tile": self._blob(tiles)})
        return np.exp(log_s), np.mod(np.arctan2(cs[:, 1], cs[:, 0]), 2 * math.pi), conf

    def _estimate(self, uav: np.ndarray, tile: np.ndarray, prior: AdapterPrior) -> AdapterResult:
        crops = prepare_crops(uav, tile, prior, self.use_footprint)
        s, yaw, conf = self.predict_crops([crops.uav], [crops.tile])
        return AdapterResult(float(s[0]) * crops.to_contract_scale, float(yaw[0]), float(conf[0]), {"crop_scale": float(s[0])})
