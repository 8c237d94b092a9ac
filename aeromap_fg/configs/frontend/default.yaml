# Front end (aeromap_fg.frontend.localizer.LocalizerConfig); every key optional.
matcher: auto              # auto | sift | aliked-lightglue | xfeat-lighterglue | roma | entry-point name
matcher_config: {}
adapter: none              # none (prior heading) | fourier-mellin | learned
adapter_config: {}
use_prior_heading: true
min_adapter_confidence: 0.0
yaw_check_inliers: 30      # adapter rectification with fewer PnP inliers: also match it turned by each offset, keep the best
yaw_check_offsets_deg: [90.0, 180.0, 270.0]   # the adapter yaw ambiguities tried, in order ([180.0]: the spectrum's only)
osm_mask: true             # drop matches on OSM buildings before DEM lifting
osm_dilate_m: 2.0         # grow the building mask (OSM misregistration, facades)
osm_lean_height_m: 0.0     # > 0: sweep it along the map's building lean (site satellite_view) for roofs this tall (measured: no gain)
footprint_margin: 1.4      # rectified tile side = margin x footprint width + 2 x prior_radius_m
prior_radius_m: 25.0
match_scale: 1.0          # match at this fraction of the UAV resolution (faster below 1)
min_tile_px: 128
max_tile_px: 1024
baseline: none             # none (dense DEM-PnP) | homography | footprint-pnp
pnp_solver: pycolmap       # chosen by measurement, see eval/single_frame.py --compare-solvers
pnp_threshold_px: 4.0
min_matches: 12
min_inliers: 12
min_sigma_px: 0.5
