# sift (the default preset's other keys) with the map features kept on disk (map_feature_cache: disk):
# run twice, the second run detects nothing on the map (results/frontend_timing/README.md, "map features")
matcher: sift
map_feature_cache: disk
