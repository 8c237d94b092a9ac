matcher: sift
matcher_config: {max_keypoints: 2000}
map_upsample_max: 1.0
