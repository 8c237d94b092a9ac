matcher: xfeat-lighterglue
max_tile_px: 512
