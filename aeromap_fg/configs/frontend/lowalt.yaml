# Frames much finer than the map: a drone 30-120 m up (3-10 cm per pixel) over a 0.3-0.6 m
# satellite or aerial orthophoto.  SIFT on the frame blurred to the map's own blur before it
# is resized to the matching resolution (antialias psf, map_psf_sigma_px: the satellite's
# optics plus its pixel box, in map pixels), so detail the map cannot hold is not offered to
# the matcher, and a lower contrast threshold for the hazy, low-contrast map tile.  Chosen on
# the lowalt world's seed 0 and seed 1212's first half at the true pose, reported on held-out
# seeds and on NAIP cross-year pairs: results/frontend/real_imagery.md.  The map's SIFT
# features are computed once per site and cropped per frame (map_feature_cache; disk keeps
# them for later runs): the same frames at a fraction of the CPU (section 7).  On worlds whose
# frames hold no finer detail than the map the blur costs accuracy: keep the default there.
matcher: sift
matcher_config: {contrast_threshold: 0.005}
antialias: psf
map_psf_sigma_px: 0.65
map_feature_cache: memory
