# Ablation of configs/frontend/fast.yaml: without LighterGlue's early stopping (its package default).
matcher: xfeat-lighterglue
matcher_config: {runtime: onnx, top_k: 2048, depth_confidence: -1}
map_upsample_max: 1.0
