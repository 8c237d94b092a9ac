model: 'ScaleYawNet: Siamese MobileNetV3-Small (torchvision, from scratch), GAP, fusion
  [g_t, g_sat, |g_t-g_sat|, g_t*g_sat], MLP'
onnx: scale_yaw_mnv3s.onnx
input_px: 96
opset: 17
inputs: 'uav, tile: float32 (N, 3, px, px) RGB in [0, 1]; tile north-up'
outputs: log_scale (N,), yaw_cs (N, 2) unit (cos, sin) of yaw clockwise from north,
  confidence (N,), yaw_prob (N, n_bins) over bins of 360/n_bins deg starting at north
yaw_head: regression
seed: 0
config:
  seed: 0
  steps: 2400
  batch_size: 32
  lr: 0.001
  weight_decay: 0.0001
  warmup_steps: 100
  beta: 0.0
  conf_weight: 0.1
  bins_weight: 0.0
  n_bins: 72
  curriculum_frac: 0.3
  curriculum_cross_prob: 0.3
  hidden: 256
  dropout: 0.1
  threads: 1
  max_minutes: 21
  val_every: 300
  n_val: 256
  imagery:
  - ../shared/data/naip_nd
  val_east_frac: 0.3
  procedural_worlds: 0
  procedural_weight: 0.0
  procedural_size: 1024
  pairs:
    px: 96
    tile_size_m:
    - 300
    - 900
    scale:
    - 0.5
    - 2.0
    hfov_deg:
    - 50
    - 90
    max_tilt_deg: 8
    prior_offset_frac: 0.08
    cross_appearance_prob: 0.85
    blur_prob: 0.0
    pixel_noise: 0.0
  out: aeromap_fg/models/scale_yaw_mnv3s.onnx
  checkpoint: /tmp/aeromap_fg_adapter_ckpt.pt
  init_checkpoint: null
  select: scale
pair_spec:
  px: 96
  tile_size_m:
  - 300
  - 900
  scale:
  - 0.5
  - 2.0
  hfov_deg:
  - 50
  - 90
  max_tilt_deg: 8
  prior_offset_frac: 0.08
  cross_appearance_prob: 0.85
  photometric: true
  blur_prob: 0.0
  pixel_noise: 0.0
  max_tries: 200
data:
  imagery:
  - ../shared/data/naip_nd
  split: eastern 30% of each real area held out; train part in 8 dihedral variants
  procedural_worlds_train: 0
  procedural_val_world_seed: 10000 + 100*seed
training:
  steps: 2400
  best_step: 2100
  minutes: 18.5
  time_capped: false
  threads: 1
  torch: 2.14.1+cu130
  machine: x86_64
validation:
  real_cross_date:
    regression:
      n: 256
      median_abs_log_scale: 0.10898277788085978
      median_yaw_deg: 102.25057238353533
      yaw_within_10deg_pct: 6.640625
      scale_within_10pct_pct: 44.53125
      both_within_pct: 1.5625
    bins:
      n: 256
      median_abs_log_scale: 0.10898277788085978
      median_yaw_deg: 87.68153055749652
      yaw_within_10deg_pct: 5.078125
      scale_within_10pct_pct: 44.53125
      both_within_pct: 3.125
onnx_max_abs_diff_vs_torch: 1.8477439880371094e-06
history:
- step: 300
  minutes: 2.2820000131924947
  lr: 0.000962189836144302
  train:
    loss: 0.2922497270847886
    log_scale: 0.26923944720658977
    yaw_cos: 1.0003531264701928
    bce: 0.23010280399122948
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.20350044568440162
        median_yaw_deg: 97.62528898681578
        yaw_within_10deg_pct: 4.296875
        scale_within_10pct_pct: 22.65625
        both_within_pct: 2.34375
      bins:
        n: 256
        median_abs_log_scale: 0.20350044568440162
        median_yaw_deg: 96.36850845263848
        yaw_within_10deg_pct: 5.078125
        scale_within_10pct_pct: 22.65625
        both_within_pct: 0.78125
- step: 600
  minutes: 4.633437287807465
  lr: 0.0008540158878651172
  train:
    loss: 0.25173752022783813
    log_scale: 0.23500466657535649
    yaw_cos: 1.0127813326811133
    bce: 0.1673285397347008
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.1763398620881763
        median_yaw_deg: 100.25520392154326
        yaw_within_10deg_pct: 6.640625
        scale_within_10pct_pct: 24.609375
        both_within_pct: 1.5625
      bins:
        n: 256
        median_abs_log_scale: 0.1763398620881763
        median_yaw_deg: 94.42315446380297
        yaw_within_10deg_pct: 5.078125
        scale_within_10pct_pct: 24.609375
        both_within_pct: 1.171875
- step: 900
  minutes: 7.123395478725433
  lr: 0.0006919462298204834
  train:
    loss: 0.23980762339925477
    log_scale: 0.2208911847762585
    yaw_cos: 0.9880070944337618
    bce: 0.18916438319635956
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.14190668673832932
        median_yaw_deg: 96.11624608781466
        yaw_within_10deg_pct: 5.078125
        scale_within_10pct_pct: 35.9375
        both_within_pct: 1.953125
      bins:
        n: 256
        median_abs_log_scale: 0.14190668673832932
        median_yaw_deg: 89.40127495202401
        yaw_within_10deg_pct: 5.859375
        scale_within_10pct_pct: 35.9375
        both_within_pct: 2.34375
- step: 1200
  minutes: 9.916879626115163
  lr: 0.0005006544982825872
  train:
    loss: 0.2261039992340452
    log_scale: 0.20735078721289713
    yaw_cos: 0.983602475401508
    bce: 0.1875321176758236
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.12238765988373523
        median_yaw_deg: 101.90502416272878
        yaw_within_10deg_pct: 5.859375
        scale_within_10pct_pct: 41.40625
        both_within_pct: 2.34375
      bins:
        n: 256
        median_abs_log_scale: 0.12238765988373523
        median_yaw_deg: 91.2348050837681
        yaw_within_10deg_pct: 4.6875
        scale_within_10pct_pct: 41.40625
        both_within_pct: 1.953125
- step: 1500
  minutes: 12.432685911655426
  lr: 0.00030926312531420855
  train:
    loss: 0.20662618412559913
    log_scale: 0.1866227928038012
    yaw_cos: 0.9988571490023458
    bce: 0.20003390859378656
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.11813336319912363
        median_yaw_deg: 102.45124013969914
        yaw_within_10deg_pct: 5.46875
        scale_within_10pct_pct: 41.40625
        both_within_pct: 1.171875
      bins:
        n: 256
        median_abs_log_scale: 0.11813336319912363
        median_yaw_deg: 91.222708818748
        yaw_within_10deg_pct: 5.078125
        scale_within_10pct_pct: 41.40625
        both_within_pct: 3.125
- step: 1800
  minutes: 14.422185933589935
  lr: 0.0001469097124826672
  train:
    loss: 0.20055379318175415
    log_scale: 0.18047785549067247
    yaw_cos: 1.0111331923298343
    bce: 0.20075937233549748
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.11030639790188242
        median_yaw_deg: 102.86107603589222
        yaw_within_10deg_pct: 4.296875
        scale_within_10pct_pct: 45.3125
        both_within_pct: 0.78125
      bins:
        n: 256
        median_abs_log_scale: 0.11030639790188242
        median_yaw_deg: 86.15799388927486
        yaw_within_10deg_pct: 5.078125
        scale_within_10pct_pct: 45.3125
        both_within_pct: 1.953125
- step: 2100
  minutes: 16.444683051109315
  lr: 3.831109515421294e-05
  train:
    loss: 0.20141581472062028
    log_scale: 0.18256693268695803
    yaw_cos: 0.9817033247699827
    bce: 0.18848881199641268
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.10898277788085978
        median_yaw_deg: 102.25057238353533
        yaw_within_10deg_pct: 6.640625
        scale_within_10pct_pct: 44.53125
        both_within_pct: 1.5625
      bins:
        n: 256
        median_abs_log_scale: 0.10898277788085978
        median_yaw_deg: 87.68153055749652
        yaw_within_10deg_pct: 5.078125
        scale_within_10pct_pct: 44.53125
        both_within_pct: 3.125
- step: 2400
  minutes: 18.47976361513138
  lr: 4.2836818542335566e-10
  train:
    loss: 0.19564673209554
    log_scale: 0.17255520302270466
    yaw_cos: 0.9951966609293239
    bce: 0.23091527979495907
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.11265758192110158
        median_yaw_deg: 102.60691477872126
        yaw_within_10deg_pct: 6.25
        scale_within_10pct_pct: 45.703125
        both_within_pct: 2.734375
      bins:
        n: 256
        median_abs_log_scale: 0.11265758192110158
        median_yaw_deg: 89.69381536927025
        yaw_within_10deg_pct: 5.46875
        scale_within_10pct_pct: 45.703125
        both_within_pct: 3.125
command: aeromap-fg train-adapter --config configs/adapter/train.yaml
