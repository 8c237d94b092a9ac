# Training run of the shipped learned scale-yaw adapter (aeromap_fg/models/scale_yaw_mnv3s.onnx).
# aeromap-fg train-adapter --config configs/adapter/train.yaml
# Paths are relative to the directory you run from (the repository root).
seed: 0
steps: 3000
batch_size: 32
lr: 0.002
weight_decay: 0.0001
warmup_steps: 150
beta: 1.0            # weight of (1 - cos(yaw error)) against |log-scale error|
conf_weight: 0.1
bins_weight: 1.0     # auxiliary yaw-bin cross-entropy (0 = the paper's loss only); see training/model.py
n_bins: 72
curriculum_frac: 0.3         # share of cross-date pairs ramps from curriculum_cross_prob to
curriculum_cross_prob: 0.3   # pairs.cross_appearance_prob over the first 30 % of training
hidden: 256
dropout: 0.1
threads: 1
max_minutes: 38
val_every: 250
n_val: 256
imagery: [../shared/data/naip_nd]   # folders of co-registered GeoTIFFs, one area at >= 2 dates
val_east_frac: 0.3                  # eastern 30 % of each area is held out for validation
procedural_worlds: 6
procedural_weight: 0.35
pairs:
  px: 96
  tile_size_m: [300, 900]
  scale: [0.5, 2.0]
  hfov_deg: [50, 90]
  max_tilt_deg: 8
  prior_offset_frac: 0.08
  cross_appearance_prob: 0.85
out: aeromap_fg/models/scale_yaw_mnv3s.onnx
checkpoint: /tmp/aeromap_fg_adapter_ckpt.pt
