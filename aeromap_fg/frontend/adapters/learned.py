"""The ``learned`` adapter: the paper's Siamese MobileNetV3-Small regressor, run with onnxruntime.

The network (``aeromap_fg.training.model``) was trained from scratch on synthetic pairs
(``aeromap-fg train-adapter``); the shipped ONNX file and its card (training config,
seed, data, reached validation errors) live in ``aeromap_fg/models``.  No torch here.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np

from aeromap_fg.errors import ConfigError, InputError, PluginError
from aeromap_fg.frontend.adapters.base import AdapterPrior, AdapterResult, ScaleYawAdapter, prepare_crops, resize_square

log = logging.getLogger(__name__)

#: Share of uniformly random yaw guesses within 10 deg of the truth.
CHANCE_YAW_WITHIN_10_PCT = 100 * 20 / 360

#: Median |log s| error of a constant guess s = 1 when log s is uniform on [log 0.5, log 2]
#: (the training range): half of log 2.
CHANCE_MEDIAN_ABS_LOG_SCALE = math.log(2) / 2


def informative(validation: dict[str, float]) -> tuple[bool, bool]:
    """(yaw, scale) of a model whose card reached these validation figures are better than
    chance by a clear margin: yaw within 10 deg at least twice chance; median |log s| at
    most 0.85 of chance (0.295)."""
    within = validation.get("yaw_within_10deg_pct")
    med = validation.get("median_abs_log_scale")
    yaw_ok = within is not None and within >= 2 * CHANCE_YAW_WITHIN_10_PCT
    scale_ok = med is not None and med <= 0.85 * CHANCE_MEDIAN_ABS_LOG_SCALE
    return yaw_ok, scale_ok


#: The model shipped with the package.
DEFAULT_MODEL = Path(__file__).resolve().parents[2] / "models" / "scale_yaw_mnv3s.onnx"


def bins_to_yaw(yaw_prob: np.ndarray) -> np.ndarray:
    """Peak of each yaw-bin distribution (bins of 2 pi / n from north), refined by the
    circular mean over the peak and two neighbours each side (numpy twin of
    ``aeromap_fg.training.model.bins_to_yaw``)."""
    n = yaw_prob.shape[1]
    centres = (np.arange(n) + 0.5) * (2 * math.pi / n)
    idx = (np.argmax(yaw_prob, axis=1)[:, None] + np.arange(-2, 3)[None, :]) % n
    w = np.take_along_axis(yaw_prob, idx, axis=1)
    ang = centres[idx]
    return np.mod(np.arctan2((w * np.sin(ang)).sum(1), (w * np.cos(ang)).sum(1)), 2 * math.pi)


class LearnedAdapter(ScaleYawAdapter):
    """ONNX scale-yaw regressor.

    model_path: .onnx file (default: the shipped model); threads: onnxruntime intra-op
    threads (1 keeps it predictable next to the matcher); use_footprint: crop the tile
    to the prior's expected footprint first (the model was trained on scales 0.5-2 around
    the tile it is given); yaw_head: ``auto`` (the head the training validation preferred,
    read from the model's metadata), ``regression`` (the paper's (cos, sin) output) or
    ``bins`` (the yaw-bin distribution's peak); yaw_source: ``auto`` (the model's yaw when
    its card shows it beats chance, else ``fourier-mellin``: auto never returns the prior
    heading, so a wrong metadata heading is not passed through), ``model``, ``prior`` (the
    prior heading, as the ``none`` adapter; the model then gives scale only; asked for by
    name only) or ``fourier-mellin`` (the model's scale sets the
    footprint, then Fourier-Mellin phase correlation finds the yaw, searching scales within
    ``fm_scale_tolerance`` of the model's; the model's scale is kept and the correlation is
    the confidence).
    fm_config: other options of that Fourier-Mellin stage (see fourier_mellin).
    """

    name = "learned"

    def __init__(self, model_path: str | Path | None = None, threads: int = 1, use_footprint: bool = True, yaw_head: str = "auto",
                 yaw_source: str = "auto", fm_scale_tolerance: float = 1.3, fm_config: dict | None = None) -> None:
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
        outputs = [o.name for o in self._sess.get_outputs()]
        meta = self._sess.get_modelmeta().custom_metadata_map
        if yaw_head == "auto":
            yaw_head = meta.get("aeromap_fg.yaw_head", "regression")
        if yaw_head not in ("regression", "bins"):
            raise ConfigError(f"learned adapter: yaw_head must be auto, regression or bins, got {yaw_head!r}")
        if yaw_head == "bins" and "yaw_prob" not in outputs:
            raise ConfigError(f"learned adapter: {path} has no yaw_prob output for yaw_head=bins")
        self.yaw_head = yaw_head
        if yaw_source not in ("auto", "model", "prior", "fourier-mellin"):
            raise ConfigError(f"learned adapter: yaw_source must be auto, model, prior or fourier-mellin, got {yaw_source!r}")
        if not (np.isfinite(fm_scale_tolerance) and fm_scale_tolerance > 1.0):
            raise ConfigError(f"learned adapter: fm_scale_tolerance must be > 1, got {fm_scale_tolerance}")
        self.validation = {k.removeprefix("aeromap_fg.val_"): float(v) for k, v in meta.items() if k.startswith("aeromap_fg.val_")}
        self.yaw_informative, self.scale_informative = informative(self.validation)
        if self.validation and not self.yaw_informative:
            # a head that never beat chance must not pass silently for a working adapter
            log.warning("learned adapter %s: its validation reached only %.1f %% of yaw errors within 10 deg "
                        "(chance %.1f %%); its yaw output is not informative%s", path.name, self.validation.get("yaw_within_10deg_pct", float("nan")),
                        CHANCE_YAW_WITHIN_10_PCT, "" if not self.scale_informative else " (its scale is: median |log s| error %.3f, chance %.3f)"
                        % (self.validation["median_abs_log_scale"], CHANCE_MEDIAN_ABS_LOG_SCALE))
        if self.validation and not self.scale_informative:
            log.warning("learned adapter %s: its validation median |log-scale| error %.3f is no better than chance (%.3f); "
                        "its scale output is not informative, retrain it (aeromap-fg train-adapter)", path.name,
                        self.validation.get("median_abs_log_scale", float("nan")), CHANCE_MEDIAN_ABS_LOG_SCALE)
        # a yaw at chance would rotate the tile at random: measure it then (Fourier-Mellin at the
        # model's scale); the prior heading only when asked for by name (the localizer decides
        # whether a heading is trusted, from the prior's covariance)
        self.yaw_source = yaw_source if yaw_source != "auto" else ("model" if self.yaw_informative else "fourier-mellin")
        self._fm = None
        if yaw_source == "fourier-mellin" or (yaw_source == "auto" and not self.yaw_informative):
            from aeromap_fg.frontend.adapters.fourier_mellin import FourierMellinAdapter

            options = {**(fm_config or {}), "scale_range": (1.0 / fm_scale_tolerance, fm_scale_tolerance)}
            self._fm = FourierMellinAdapter(**options)
        self._outputs = [n for n in ("log_scale", "yaw_cs", "confidence", "yaw_prob") if n in outputs]

    def _blob(self, images: list[np.ndarray]) -> np.ndarray:
        return np.stack([resize_square(im, self.px) for im in images]).transpose(0, 3, 1, 2).astype(np.float32) / 255.0

    def predict_crops(self, uav_squares: list[np.ndarray], tiles: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Batch inference on already-cropped squares: (crop scale, yaw rad, confidence) arrays."""
        if len(uav_squares) != len(tiles):
            raise InputError(f"predict_crops: {len(uav_squares)} UAV images but {len(tiles)} tiles")
        out = dict(zip(self._outputs, self._sess.run(self._outputs, {"uav": self._blob(uav_squares), "tile": self._blob(tiles)})))
        if self.yaw_head == "bins":
            yaw = bins_to_yaw(out["yaw_prob"])
        else:
            yaw = np.mod(np.arctan2(out["yaw_cs"][:, 1], out["yaw_cs"][:, 0]), 2 * math.pi)
        return np.exp(out["log_scale"]), yaw, out["confidence"]

    def _estimate(self, uav: np.ndarray, tile: np.ndarray, prior: AdapterPrior) -> AdapterResult:
        crops = prepare_crops(uav, tile, prior, self.use_footprint)
        s, yaw, conf = self.predict_crops([crops.uav], [crops.tile])
        extras = {"crop_scale": float(s[0]), "yaw_source": "model"}
        scale = float(s[0]) * crops.to_contract_scale
        if self.yaw_source == "model":
            return AdapterResult(scale, float(yaw[0]), float(conf[0]), extras)
        extras["model_yaw_rad"] = float(yaw[0])
        if self.yaw_source == "prior" and prior.heading_rad is not None:
            extras["yaw_source"] = "prior"
            return AdapterResult(scale, float(np.mod(prior.heading_rad, 2 * math.pi)), float(conf[0]), extras)
        if self._fm is None:  # yaw_source prior without a prior heading: north-up, as ``none``
            extras["yaw_source"] = "north"
            return AdapterResult(scale, 0.0, float(conf[0]), extras)
        if not (math.isfinite(scale) and scale > 0):  # out of the model's range: nothing to search around
            extras["yaw_source"] = "none"
            return AdapterResult(scale, 0.0, 0.0, extras)  # no yaw (north-up, confidence 0), never the prior's
        # the model's footprint, then Fourier-Mellin for the yaw
        side = prior.tile_size_m or 1.0
        fm = self._fm.estimate(uav, tile, AdapterPrior(tile_size_m=side, footprint_m=scale * side))
        extras.update(yaw_source="fourier-mellin", model_scale=scale, fm=fm.extras)
        if fm.confidence <= 0.0:  # no candidate in the tolerance: the model's scale, no yaw
            extras["yaw_source"] = "none"
            return AdapterResult(scale, 0.0, 0.0, extras)
        # the yaw only: on held-out cross-year pairs the model's scale is the better one
        return AdapterResult(scale, fm.yaw_rad, fm.confidence, extras)
