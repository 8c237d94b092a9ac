# Ablation of configs/frontend/fast.yaml: the same with XFeat's backbone in torch.
matcher: xfeat-lighterglue
matcher_config: {runtime: torch, top_k: 2048, depth_confidence: 0.95}
map_upsample_max: 1.0
