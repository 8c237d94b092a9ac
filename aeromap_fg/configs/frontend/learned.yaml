# Learned matcher on the CPU: ALIKED + LightGlue with both images matched at <= 512 px tiles
# (the dense network dominates the cost; see `python -m aeromap_fg.benchmarks.registration` for the trade-off).
matcher: aliked-lightglue
matcher_config: {max_keypoints: 1024}
max_tile_px: 512
