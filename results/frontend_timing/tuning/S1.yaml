matcher: sift
map_upsample_max: 1.0
