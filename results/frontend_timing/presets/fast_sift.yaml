# Ablation (was a candidate preset; not shipped): RootSIFT at the map's own resolution, the map
# never upsampled (map_upsample_max 1), the UAV frame allowed down to 192 px wide.  260-330 ms
# CPU per frame with a heading, but 0-2 of 4 frames within 5 m on the held-out worlds against
# 3/4 for sift's defaults (README.md here).
matcher: sift
map_upsample_max: 1.0
min_match_image_px: 192
