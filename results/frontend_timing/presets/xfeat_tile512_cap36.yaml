matcher: xfeat-lighterglue
max_tile_px: 512
max_registrations: 36
