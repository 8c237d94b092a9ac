# Options of the learned scale-yaw adapter (make_adapter("learned", **this)).
model_path: null        # null = the shipped aeromap_fg/models/scale_yaw_mnv3s.onnx
threads: 1              # onnxruntime intra-op threads
use_footprint: true     # crop the tile to the prior's expected footprint first
yaw_source: auto        # auto: model yaw if its card beats chance, else the prior heading; model | prior
