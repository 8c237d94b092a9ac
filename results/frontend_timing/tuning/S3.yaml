matcher: sift
map_upsample_max: 1.0
min_match_image_px: 192
