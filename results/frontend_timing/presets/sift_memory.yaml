# sift (the default preset's other keys) with the map features computed once per site in memory
# (map_feature_cache: memory; the default is off): results/frontend_timing/README.md, "map features"
matcher: sift
map_feature_cache: memory
