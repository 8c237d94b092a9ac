matcher: xfeat-lighterglue
matcher_config: {runtime: onnx, top_k: 1024, tile_top_k: 2048, depth_confidence: 0.95}
map_upsample_max: 1.0
