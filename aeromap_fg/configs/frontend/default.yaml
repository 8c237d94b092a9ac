# Front end (aeromap_fg.frontend.localizer.LocalizerConfig); every key optional.
matcher: auto              # auto | sift | aliked-lightglue | xfeat-lighterglue | roma | entry-point name
matcher_config: {}
adapter: none              # none (prior heading) | fourier-mellin | learned
adapter_config: {}
use_prior_heading: true    # false: adapter none rectifies north-up (the yaw check still turns it)
no_heading: false          # withhold every heading (adapter and fallback): the adapter's yaw or north-up, then the yaw check
heading_trust_sigma_deg: 15.0  # prior covariance heading sigma at most this: rectify with the prior heading, not the adapter's yaw
min_adapter_confidence: 0.0
adapter_scale_band: [0.5, 2.0] # adapter footprint / altitude-prior footprint outside this: refused, the prior's used
yaw_check_inliers: 30      # any rectification (adapter none too) with fewer PnP inliers: also match it turned by each offset, keep the best
yaw_check_offsets_deg: [90.0, 180.0, 270.0]   # the adapter yaw ambiguities tried, in order ([180.0]: the spectrum's only)
yaw_check_turns: tile       # tile: the tile rendered at each turned heading | frame: the UAV frame turned, each tile detected once (preset fast)
osm_mask: true             # drop matches on OSM buildings before DEM lifting
osm_dilate_m: 2.0         # grow the building mask (OSM misregistration, facades)
vegetation_mask: true      # also drop matches on the site's vegetation layer (tree crowns lift onto the bare earth like roofs)
vegetation_dilate_m: 1.0
building_lift: drop        # drop (the paper) | dsm: matches on buildings lifted on the site's dsm.tif along the map's line of sight
vegetation_lift: drop      # drop | dsm: the same for the vegetation mask (measured: crown matches are false matches; drop)
osm_lean_height_m: 0.0     # > 0: sweep it along the map's building lean (site satellite_view) for roofs this tall (measured: no gain)
footprint_margin: 1.4      # rectified tile side = margin x footprint width + 2 x search radius
prior_radius_m: 25.0       # search radius when localize() gets no prior covariance
search_sigma_k: 3.0        # with one: k x the horizontal 1-sigma (per tile axis) ...
search_overlap_fraction: 0.25 # ... less this fraction of the footprint width (it may stick out of the tile) ...
min_search_radius_m: 5.0   # ... clipped to [min, max]
max_search_radius_m: 150.0
search_mode: auto          # region larger than one max_tile_px tile: auto (tiles while <= max_search_tiles, else coarse) | tiles | coarse
max_search_tiles: 9
max_registrations: 36     # tiles x yaw turns matched per frame at most (36 = 9 x 4: no cap; lower trades found frames for latency)
screen_registrations: 0    # > 0 (matchers with features: sift, xfeat-lighterglue): a weak first registration is followed by a cheap
screen_keypoints: 512      # screening of every (tile, turn) on this many features at screen_gsd_factor x the matching GSD,
screen_gsd_factor: 2.0     # and only the best screen_registrations are registered in full (preset fast)
min_footprint_on_map: 0.25 # less of the prior footprint on the map: prior_outside_map
# matching resolution: at about the map's, the map upsampled at most map_upsample_max times,
# never finer than match_scale x the UAV's, the UAV image at least min_match_image_px wide
match_scale: 1.0
map_upsample_max: 2.0
min_match_image_px: 512
antialias: area            # area (box resize) | psf: the frame first blurred to the map's blur (frames much finer than the map: preset lowalt)
map_psf_sigma_px: 0.65     # the map's blur in map pixels (optics + pixel box), used by antialias psf
normalise: none            # grey-level normalisation of frame and tile: none | clahe | meanstd | histmatch (frontend.photometric)
map_feature_cache: "off"  # rotation-invariant matchers (sift): map features once per site, cropped per tile: off | memory | disk (map_feature_dir, default ~/.cache/aeromap_fg/map_features); pays where frames revisit the map
map_feature_chunk_px: 512  # their chunks (with 64 px margins), at matching resolutions of the map GSD over powers of 2**(1/4)
min_tile_px: 128
max_tile_px: 1024
min_agl_m: 5.0             # prior lower above the DEM: localized at a height its vertical k-sigma admits (extras height_rule), else prior_below_ground
max_agl_m: 3000.0
# pose_solver: dem-pnp     # the last step of a registration (plugins.POSE_SOLVERS): dem-pnp (unset: the default) | homography | footprint-pnp | entry-point name
pose_solver_config: {}     # (the former key baseline: homography | footprint-pnp still works)
pnp_solver: pycolmap       # chosen by measurement, see `python -m aeromap_fg.benchmarks.single_frame solvers`
pnp_threshold_px: 4.0      # pixels at the matching resolution (ground: x match_gsd_m); extras pnp_threshold_uav_px
min_matches: 12
min_inliers: 12
min_sigma_px: 0.5
