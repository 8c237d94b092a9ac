# Real map priors under synthetic buildings: the NAIP orthophoto of a North Dakota
# quarter-quad (2012) is the satellite map, the same place in 2020 is what the UAV sees
# (real multi-year appearance change); synthetic buildings, trees and their shadows on top.
# Paths are relative to the working directory or the repository root.
name: naip_nd
seed: 11
camera: {width: 640, height: 480, hfov_deg: 70.0}
sites:
  - name: naip_nd_site
    origin_lat: 47.02035
    origin_lon: -99.15481
    size_m: [1400.0, 1400.0]
    gsd_m: 1.0
    terrain: {base_height_m: 560.0, relief_m: 10.0}
    layout: {urban_fraction: 0.1, suburban_fraction: 0.25, water_fraction: 0.0}
    osm: {completeness: 0.8}
    map_appearance:
      texture_geotiff: ../shared/data/naip_nd/m_4709963_se_14_1_20120731.tif
      sun_azimuth_deg: 160.0
      sun_elevation_deg: 55.0
    frame_appearance:
      texture_geotiff: ../shared/data/naip_nd/m_4709963_se_14_1_20200831.tif
      season: summer
      sun_azimuth_deg: 230.0
      sun_elevation_deg: 38.0
flights:
  - name: naip_nd_flight
    site: naip_nd_site
    pattern: loop
    length_m: 1200.0
    altitude_agl_m: [100.0, 140.0]
    speed_mps: [8.0, 11.0]
    frame_rate_hz: 1.0
