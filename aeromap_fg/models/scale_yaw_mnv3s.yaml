model: 'ScaleYawNet: Siamese MobileNetV3-Small (torchvision, from scratch), GAP, fusion
  [g_t, g_sat, |g_t-g_sat|, g_t*g_sat], MLP'
onnx: scale_yaw_mnv3s.onnx
input_px: 96
opset: 17
inputs: 'uav, tile: float32 (N, 3, px, px) RGB in [0, 1]; tile north-up'
outputs: log_scale (N,), yaw_cs (N, 2) unit (cos, sin) of yaw clockwise from north,
  confidence (N,), yaw_prob (N, n_bins) over bins of 360/n_bins deg starting at north
yaw_head: bins
seed: 0
config:
  seed: 0
  steps: 3000
  batch_size: 32
  lr: 0.002
  weight_decay: 0.0001
  warmup_steps: 150
  beta: 1.0
  conf_weight: 0.1
  bins_weight: 1.0
  n_bins: 72
  curriculum_frac: 0.3
  curriculum_cross_prob: 0.3
  hidden: 256
  dropout: 0.1
  threads: 1
  max_minutes: 38
  val_every: 250
  n_val: 256
  imagery:
  - ../shared/data/naip_nd
  val_east_frac: 0.3
  procedural_worlds: 6
  procedural_weight: 0.35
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
  out: aeromap_fg/models/scale_yaw_mnv3s.onnx
  checkpoint: /tmp/aeromap_fg_adapter_ckpt.pt
  init_checkpoint: null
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
  max_tries: 200
data:
  imagery:
  - ../shared/data/naip_nd
  split: eastern 30% of each real area held out; train part in 8 dihedral variants
  procedural_worlds_train: 6
  procedural_val_world_seed: 10000 + 100*seed
training:
  steps: 3000
  best_step: 750
  minutes: 34.1
  time_capped: false
  threads: 1
  torch: 2.14.1+cu130
  machine: x86_64
validation:
  real_cross_date:
    regression:
      n: 256
      median_abs_log_scale: 0.32741599935533106
      median_yaw_deg: 90.6599225754801
      yaw_within_10deg_pct: 3.90625
      scale_within_10pct_pct: 14.84375
      both_within_pct: 0.78125
    bins:
      n: 256
      median_abs_log_scale: 0.32741599935533106
      median_yaw_deg: 76.1466389906868
      yaw_within_10deg_pct: 6.640625
      scale_within_10pct_pct: 14.84375
      both_within_pct: 1.171875
  procedural:
    regression:
      n: 128
      median_abs_log_scale: 0.33824466668074415
      median_yaw_deg: 85.75721876566048
      yaw_within_10deg_pct: 2.34375
      scale_within_10pct_pct: 17.96875
      both_within_pct: 0.0
    bins:
      n: 128
      median_abs_log_scale: 0.33824466668074415
      median_yaw_deg: 100.88698947589472
      yaw_within_10deg_pct: 2.34375
      scale_within_10pct_pct: 17.96875
      both_within_pct: 0.0
onnx_max_abs_diff_vs_torch: 1.3709068298339844e-06
history:
- step: 250
  minutes: 2.6683632294336954
  lr: 0.0019661963312817147
  train:
    loss: 5.648861665202863
    log_scale: 0.33020608364307646
    yaw_cos: 0.9861214140638904
    yaw_ce: 4.299334771978096
    bce: 0.3319939507464351
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.30628108141803784
        median_yaw_deg: 89.11528491356293
        yaw_within_10deg_pct: 5.859375
        scale_within_10pct_pct: 13.671875
        both_within_pct: 1.171875
      bins:
        n: 256
        median_abs_log_scale: 0.30628108141803784
        median_yaw_deg: 86.49392296953806
        yaw_within_10deg_pct: 6.25
        scale_within_10pct_pct: 13.671875
        both_within_pct: 1.171875
    procedural:
      regression:
        n: 128
        median_abs_log_scale: 0.35591188118016626
        median_yaw_deg: 73.10573085566105
        yaw_within_10deg_pct: 7.8125
        scale_within_10pct_pct: 19.53125
        both_within_pct: 2.34375
      bins:
        n: 128
        median_abs_log_scale: 0.35591188118016626
        median_yaw_deg: 73.69595163487503
        yaw_within_10deg_pct: 9.375
        scale_within_10pct_pct: 19.53125
        both_within_pct: 0.0
- step: 500
  minutes: 4.632875394821167
  lr: 0.0018665485276128189
  train:
    loss: 5.672403851866803
    log_scale: 0.3398485730835814
    yaw_cos: 1.0205306893821502
    yaw_ce: 4.293583024368024
    bce: 0.18441566834734147
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.3117834351819154
        median_yaw_deg: 95.80447484607342
        yaw_within_10deg_pct: 3.90625
        scale_within_10pct_pct: 13.28125
        both_within_pct: 0.390625
      bins:
        n: 256
        median_abs_log_scale: 0.3117834351819154
        median_yaw_deg: 98.87268131229332
        yaw_within_10deg_pct: 4.296875
        scale_within_10pct_pct: 13.28125
        both_within_pct: 0.78125
    procedural:
      regression:
        n: 128
        median_abs_log_scale: 0.3335830187872042
        median_yaw_deg: 104.23471278247538
        yaw_within_10deg_pct: 7.8125
        scale_within_10pct_pct: 15.625
        both_within_pct: 0.0
      bins:
        n: 128
        median_abs_log_scale: 0.3335830187872042
        median_yaw_deg: 103.7580613147424
        yaw_within_10deg_pct: 2.34375
        scale_within_10pct_pct: 15.625
        both_within_pct: 0.78125
- step: 750
  minutes: 6.9278122067451475
  lr: 0.0017078468738262603
  train:
    loss: 5.668570561341461
    log_scale: 0.33189719215760727
    yaw_cos: 1.0129668451163096
    yaw_ce: 4.291929745831573
    bce: 0.31776788882654905
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.32741599935533106
        median_yaw_deg: 90.6599225754801
        yaw_within_10deg_pct: 3.90625
        scale_within_10pct_pct: 14.84375
        both_within_pct: 0.78125
      bins:
        n: 256
        median_abs_log_scale: 0.32741599935533106
        median_yaw_deg: 76.1466389906868
        yaw_within_10deg_pct: 6.640625
        scale_within_10pct_pct: 14.84375
        both_within_pct: 1.171875
    procedural:
      regression:
        n: 128
        median_abs_log_scale: 0.33824466668074415
        median_yaw_deg: 85.75721876566048
        yaw_within_10deg_pct: 2.34375
        scale_within_10pct_pct: 17.96875
        both_within_pct: 0.0
      bins:
        n: 128
        median_abs_log_scale: 0.33824466668074415
        median_yaw_deg: 100.88698947589472
        yaw_within_10deg_pct: 2.34375
        scale_within_10pct_pct: 17.96875
        both_within_pct: 0.0
- step: 1000
  minutes: 9.565297456582387
  lr: 0.00150090662536071
  train:
    loss: 5.619560116790666
    log_scale: 0.32651268255021704
    yaw_cos: 0.9958829079514289
    yaw_ce: 4.28229170381467
    bce: 0.14872827572836947
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.3014760277427462
        median_yaw_deg: 91.53016614177044
        yaw_within_10deg_pct: 6.640625
        scale_within_10pct_pct: 16.40625
        both_within_pct: 1.5625
      bins:
        n: 256
        median_abs_log_scale: 0.3014760277427462
        median_yaw_deg: 85.44842602696974
        yaw_within_10deg_pct: 7.421875
        scale_within_10pct_pct: 16.40625
        both_within_pct: 1.171875
    procedural:
      regression:
        n: 128
        median_abs_log_scale: 0.32757738924295543
        median_yaw_deg: 75.01337537008892
        yaw_within_10deg_pct: 10.15625
        scale_within_10pct_pct: 19.53125
        both_within_pct: 2.34375
      bins:
        n: 128
        median_abs_log_scale: 0.32757738924295543
        median_yaw_deg: 84.39825968264455
        yaw_within_10deg_pct: 7.03125
        scale_within_10pct_pct: 19.53125
        both_within_pct: 0.78125
- step: 1250
  minutes: 13.391831318537394
  lr: 0.0012598304181641647
  train:
    loss: 5.633880088942233
    log_scale: 0.33465555514566697
    yaw_cos: 0.9992337849432997
    yaw_ce: 4.285263711907646
    bce: 0.14727054685092386
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.28071857003127393
        median_yaw_deg: 86.0278716143403
        yaw_within_10deg_pct: 5.46875
        scale_within_10pct_pct: 17.1875
        both_within_pct: 1.171875
      bins:
        n: 256
        median_abs_log_scale: 0.28071857003127393
        median_yaw_deg: 94.14489255701665
        yaw_within_10deg_pct: 4.6875
        scale_within_10pct_pct: 17.1875
        both_within_pct: 0.0
    procedural:
      regression:
        n: 128
        median_abs_log_scale: 0.3451201936420502
        median_yaw_deg: 78.43139373080226
        yaw_within_10deg_pct: 3.125
        scale_within_10pct_pct: 17.1875
        both_within_pct: 0.78125
      bins:
        n: 128
        median_abs_log_scale: 0.3451201936420502
        median_yaw_deg: 104.9873363360754
        yaw_within_10deg_pct: 7.8125
        scale_within_10pct_pct: 17.1875
        both_within_pct: 2.34375
- step: 1500
  minutes: 16.177523942788444
  lr: 0.0010010471973598
  train:
    loss: 5.626177313255527
    log_scale: 0.33393002899311763
    yaw_cos: 0.9988530255786732
    yaw_ce: 4.280957092570556
    bce: 0.1243716490449794
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.2995886669513388
        median_yaw_deg: 93.3131123472636
        yaw_within_10deg_pct: 5.859375
        scale_within_10pct_pct: 15.234375
        both_within_pct: 1.5625
      bins:
        n: 256
        median_abs_log_scale: 0.2995886669513388
        median_yaw_deg: 90.79082912733892
        yaw_within_10deg_pct: 5.078125
        scale_within_10pct_pct: 15.234375
        both_within_pct: 1.171875
    procedural:
      regression:
        n: 128
        median_abs_log_scale: 0.35262992257965
        median_yaw_deg: 93.6212836524254
        yaw_within_10deg_pct: 3.125
        scale_within_10pct_pct: 17.1875
        both_within_pct: 0.78125
      bins:
        n: 128
        median_abs_log_scale: 0.35262992257965
        median_yaw_deg: 75.00757676685468
        yaw_within_10deg_pct: 5.46875
        scale_within_10pct_pct: 17.1875
        both_within_pct: 1.5625
- step: 1750
  minutes: 19.867316416899364
  lr: 0.0007421926117859402
  train:
    loss: 5.636202932972047
    log_scale: 0.33440925738234484
    yaw_cos: 1.0065580252061954
    yaw_ce: 4.282022745721181
    bce: 0.1321287812839567
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.29492068612354594
        median_yaw_deg: 89.13329612240426
        yaw_within_10deg_pct: 4.296875
        scale_within_10pct_pct: 15.234375
        both_within_pct: 0.390625
      bins:
        n: 256
        median_abs_log_scale: 0.29492068612354594
        median_yaw_deg: 89.9850751260471
        yaw_within_10deg_pct: 5.859375
        scale_within_10pct_pct: 15.234375
        both_within_pct: 1.5625
    procedural:
      regression:
        n: 128
        median_abs_log_scale: 0.34585493081062896
        median_yaw_deg: 103.40248667550787
        yaw_within_10deg_pct: 4.6875
        scale_within_10pct_pct: 19.53125
        both_within_pct: 0.0
      bins:
        n: 128
        median_abs_log_scale: 0.34585493081062896
        median_yaw_deg: 96.51246493468027
        yaw_within_10deg_pct: 8.59375
        scale_within_10pct_pct: 19.53125
        both_within_pct: 0.0
- step: 2000
  minutes: 23.773836374282837
  lr: 0.0005009071736720156
  train:
    loss: 5.626059458613733
    log_scale: 0.33412162159267844
    yaw_cos: 1.002032123322713
    yaw_ce: 4.2793547076738445
    bce: 0.10550987428704102
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.28723246231334965
        median_yaw_deg: 89.50586660624361
        yaw_within_10deg_pct: 7.421875
        scale_within_10pct_pct: 14.84375
        both_within_pct: 1.953125
      bins:
        n: 256
        median_abs_log_scale: 0.28723246231334965
        median_yaw_deg: 95.25660829727377
        yaw_within_10deg_pct: 5.46875
        scale_within_10pct_pct: 14.84375
        both_within_pct: 1.171875
    procedural:
      regression:
        n: 128
        median_abs_log_scale: 0.35194369399580205
        median_yaw_deg: 84.89003714486688
        yaw_within_10deg_pct: 3.125
        scale_within_10pct_pct: 14.84375
        both_within_pct: 1.5625
      bins:
        n: 128
        median_abs_log_scale: 0.35194369399580205
        median_yaw_deg: 78.78633111384005
        yaw_within_10deg_pct: 7.03125
        scale_within_10pct_pct: 14.84375
        both_within_pct: 0.0
- step: 2250
  minutes: 26.198639074961346
  lr: 0.00029363408688245
  train:
    loss: 5.610206839314277
    log_scale: 0.33702715428311425
    yaw_cos: 0.9823675460928685
    yaw_ce: 4.280620601136925
    bce: 0.10191543672967249
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.30356872400264895
        median_yaw_deg: 89.09818542129025
        yaw_within_10deg_pct: 3.125
        scale_within_10pct_pct: 15.234375
        both_within_pct: 0.390625
      bins:
        n: 256
        median_abs_log_scale: 0.30356872400264895
        median_yaw_deg: 89.46862061724035
        yaw_within_10deg_pct: 3.90625
        scale_within_10pct_pct: 15.234375
        both_within_pct: 0.390625
    procedural:
      regression:
        n: 128
        median_abs_log_scale: 0.351448682824517
        median_yaw_deg: 91.65254981237538
        yaw_within_10deg_pct: 2.34375
        scale_within_10pct_pct: 16.40625
        both_within_pct: 0.0
      bins:
        n: 128
        median_abs_log_scale: 0.351448682824517
        median_yaw_deg: 95.65113026901747
        yaw_within_10deg_pct: 4.6875
        scale_within_10pct_pct: 16.40625
        both_within_pct: 1.5625
- step: 2500
  minutes: 29.07613881031672
  lr: 0.00013449866974698122
  train:
    loss: 5.608300106592295
    log_scale: 0.3348610861700567
    yaw_cos: 0.9855397233360863
    yaw_ce: 4.277252241139455
    bce: 0.1064704494611132
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.30540832473738017
        median_yaw_deg: 90.24737914961133
        yaw_within_10deg_pct: 5.078125
        scale_within_10pct_pct: 15.234375
        both_within_pct: 1.171875
      bins:
        n: 256
        median_abs_log_scale: 0.30540832473738017
        median_yaw_deg: 90.57709884783088
        yaw_within_10deg_pct: 5.46875
        scale_within_10pct_pct: 15.234375
        both_within_pct: 1.953125
    procedural:
      regression:
        n: 128
        median_abs_log_scale: 0.3583139194066389
        median_yaw_deg: 90.6924378047095
        yaw_within_10deg_pct: 3.125
        scale_within_10pct_pct: 17.96875
        both_within_pct: 0.0
      bins:
        n: 128
        median_abs_log_scale: 0.3583139194066389
        median_yaw_deg: 95.38499035414617
        yaw_within_10deg_pct: 4.6875
        scale_within_10pct_pct: 17.96875
        both_within_pct: 1.5625
- step: 2750
  minutes: 31.857636654376982
  lr: 3.434573795967988e-05
  train:
    loss: 5.613636546451004
    log_scale: 0.32516118465466054
    yaw_cos: 0.9985989239334648
    yaw_ce: 4.2792973017200335
    bce: 0.1057913903674723
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.3025537467544434
        median_yaw_deg: 89.98135290032054
        yaw_within_10deg_pct: 5.46875
        scale_within_10pct_pct: 15.625
        both_within_pct: 1.171875
      bins:
        n: 256
        median_abs_log_scale: 0.3025537467544434
        median_yaw_deg: 88.56523247685777
        yaw_within_10deg_pct: 6.640625
        scale_within_10pct_pct: 15.625
        both_within_pct: 1.953125
    procedural:
      regression:
        n: 128
        median_abs_log_scale: 0.35671224208934105
        median_yaw_deg: 89.97903405109733
        yaw_within_10deg_pct: 3.125
        scale_within_10pct_pct: 17.96875
        both_within_pct: 0.0
      bins:
        n: 128
        median_abs_log_scale: 0.35671224208934105
        median_yaw_deg: 91.71561124143481
        yaw_within_10deg_pct: 5.46875
        scale_within_10pct_pct: 17.96875
        both_within_pct: 2.34375
- step: 3000
  minutes: 34.06740865310033
  lr: 5.483113054705058e-10
  train:
    loss: 5.608192638383709
    log_scale: 0.3412213114924916
    yaw_cos: 0.9798219770768221
    yaw_ce: 4.276362468355503
    bce: 0.10786883117567882
  val:
    real_cross_date:
      regression:
        n: 256
        median_abs_log_scale: 0.30229910941830723
        median_yaw_deg: 90.03563241365464
        yaw_within_10deg_pct: 5.859375
        scale_within_10pct_pct: 15.234375
        both_within_pct: 1.171875
      bins:
        n: 256
        median_abs_log_scale: 0.30229910941830723
        median_yaw_deg: 87.97898368001725
        yaw_within_10deg_pct: 6.25
        scale_within_10pct_pct: 15.234375
        both_within_pct: 1.953125
    procedural:
      regression:
        n: 128
        median_abs_log_scale: 0.3555827921262775
        median_yaw_deg: 89.935652104584
        yaw_within_10deg_pct: 3.125
        scale_within_10pct_pct: 17.96875
        both_within_pct: 0.0
      bins:
        n: 128
        median_abs_log_scale: 0.3555827921262775
        median_yaw_deg: 93.78050560726216
        yaw_within_10deg_pct: 5.46875
        scale_within_10pct_pct: 17.96875
        both_within_pct: 1.5625
