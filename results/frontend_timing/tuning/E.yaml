matcher: xfeat-lighterglue
matcher_config: {runtime: onnx, top_k: 2048, depth_confidence: 0.95}
search_mode: coarse
