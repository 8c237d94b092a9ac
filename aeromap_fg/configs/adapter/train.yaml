# Training run of the shipped learned scale-yaw adapter (aeromap_fg/models/scale_yaw_mnv3s.onnx).
# aeromap-fg train-adapter --config aeromap_fg/configs/adapter/train.yaml
# Paths are relative to the directory you run from (the repository root).
seed: 0
steps: 2400
batch_size: 32
lr: 0.001
weight_decay: 0.0001
warmup_steps: 100
# beta (weight of (1 - cos(yaw error))) and the yaw-bin head are off in the shipped run: in
# this CPU budget the yaw terms stayed at chance and only disturbed the shared features
# (with beta 1 + bins 0.5 the held-out scale error rose 0.231 -> 0.271 over steps 300-900).
beta: 0.0
conf_weight: 0.1
bins_weight: 0.0     # auxiliary yaw-bin cross-entropy (0 = off); see training/model.py
n_bins: 72
select: scale        # keep the checkpoint with the best held-out scale error (yaw is untrained)
curriculum_frac: 0.3         # share of cross-date pairs ramps from curriculum_cross_prob to
curriculum_cross_prob: 0.3   # pairs.cross_appearance_prob over the first 30 % of training
hidden: 256
dropout: 0.1
threads: 1
max_minutes: 21
val_every: 300
n_val: 256
imagery: [../shared/data/naip_nd]   # folders of co-registered GeoTIFFs, one area at >= 2 dates
val_east_frac: 0.3                  # eastern 30 % of each area is held out for validation
procedural_worlds: 0
procedural_weight: 0.0
pairs:
  px: 96
  tile_size_m: [300, 900]
  scale: [0.5, 2.0]
  hfov_deg: [50, 90]
  max_tilt_deg: 8
  prior_offset_frac: 0.08
  cross_appearance_prob: 0.85
  blur_prob: 0.0     # blur / per-pixel noise jitter kept the training loss at chance
  pixel_noise: 0.0
out: aeromap_fg/models/scale_yaw_mnv3s.onnx
checkpoint: /tmp/aeromap_fg_adapter_ckpt.pt
