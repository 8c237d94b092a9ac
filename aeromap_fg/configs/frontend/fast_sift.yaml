# RootSIFT at the map's own resolution: the map is never upsampled (map_upsample_max 1) and
# the UAV frame may shrink to 192 px wide to meet it, so the tile holds the map's pixels and
# no interpolated ones (SIFT's cost is its scale space over the tile).  Chosen by measurement
# on the tuning world, reported on a held-out one
# (python -m aeromap_fg.benchmarks.frontend_timing; results/frontend_timing/README.md).
matcher: sift
map_upsample_max: 1.0
min_match_image_px: 192
