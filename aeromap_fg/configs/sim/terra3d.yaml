# UAV-Terra3D-like benchmark: 8 sites (dense urban core to sparse countryside, flat to hilly,
# other seasons and sun between map and frames), 20 flights, 55 km in total, 60-300 m above
# ground, 5-15 m/s, splines, loops and lawnmower patterns, nadir and forward-tilted cameras.
# Map-update frames at 1 Hz (~5,000 frames at 640x480). The maps are satellite orthophotos as sold:
# rectified on the bare earth from 6-18 deg off nadir, so buildings lean away from the sensor
# (height x tan(off-nadir): a 30 m building by 4-10 m) off their OSM footprints.
name: terra3d
seed: 2024
camera:
  width: 640
  height: 480
  hfov_deg: 70.0
  distortion: [-0.05, 0.01, 0.0, 0.0, 0.0]
flight_defaults: {frame_rate_hz: 1.0, vo_rate_hz: 0.0, gimbal_jitter_deg: 0.5, write_depth: true}
sites:
- name: t3d_dense_core
  origin_lat: 47.3717
  origin_lon: 8.5423
  size_m: [2200.0, 2200.0]
  gsd_m: 0.5
  terrain: {base_height_m: 300.0, wavelength_m: 900.0, relief_m: 20.0}
  layout:
    urban_fraction: 0.7
    suburban_fraction: 0.2
    water_fraction: 0.01
    urban_height_m: [8.0, 24.0, 60.0]
    building_coverage: 0.65
    block_size_m: [60.0, 120.0]
  osm: {completeness: 0.8}
  frame_appearance: {season: autumn, sun_azimuth_deg: 235.0, sun_elevation_deg: 32.0, brightness: 0.92, saturation: 0.85}
  map_view: {off_nadir_deg: 18.0, azimuth_deg: 200.0}
- name: t3d_old_town
  origin_lat: 50.1109
  origin_lon: 8.6821
  size_m: [2000.0, 2000.0]
  gsd_m: 0.5
  terrain: {base_height_m: 360.0, wavelength_m: 900.0, relief_m: 25.0}
  layout:
    urban_fraction: 0.6
    suburban_fraction: 0.3
    water_fraction: 0.03
    urban_height_m: [6.0, 15.0, 40.0]
    block_size_m: [50.0, 100.0]
  osm: {completeness: 0.75}
  frame_appearance: {season: spring, sun_azimuth_deg: 110.0, sun_elevation_deg: 40.0, brightness: 0.92, saturation: 0.85}
  map_view: {off_nadir_deg: 12.0, azimuth_deg: 140.0}
- name: t3d_mixed_river
  origin_lat: 48.1351
  origin_lon: 11.582
  size_m: [2400.0, 2400.0]
  gsd_m: 0.5
  terrain: {base_height_m: 420.0, wavelength_m: 900.0, relief_m: 30.0}
  layout: {urban_fraction: 0.4, suburban_fraction: 0.35, water_fraction: 0.05}
  osm: {completeness: 0.85}
  frame_appearance: {season: winter, sun_azimuth_deg: 200.0, sun_elevation_deg: 22.0, brightness: 0.92, saturation: 0.85}
  map_view: {off_nadir_deg: 10.0, azimuth_deg: 250.0}
- name: t3d_hills_town
  origin_lat: 46.948
  origin_lon: 7.4474
  size_m: [2400.0, 2400.0]
  gsd_m: 0.5
  terrain: {base_height_m: 480.0, wavelength_m: 1400.0, relief_m: 70.0}
  layout:
    urban_fraction: 0.3
    suburban_fraction: 0.35
    water_fraction: 0.02
    urban_height_m: [6.0, 14.0, 45.0]
  osm: {completeness: 0.85}
  frame_appearance: {season: autumn, sun_azimuth_deg: 260.0, sun_elevation_deg: 28.0, brightness: 0.92, saturation: 0.85}
  map_view: {off_nadir_deg: 15.0, azimuth_deg: 100.0}
- name: t3d_suburb_north
  origin_lat: 52.52
  origin_lon: 13.405
  size_m: [2000.0, 2000.0]
  gsd_m: 0.5
  terrain: {base_height_m: 540.0, wavelength_m: 900.0, relief_m: 12.0}
  layout:
    urban_fraction: 0.15
    suburban_fraction: 0.6
    water_fraction: 0.03
    suburban_height_m: [3.5, 11.0]
  osm: {completeness: 0.9}
  frame_appearance: {season: spring, sun_azimuth_deg: 80.0, sun_elevation_deg: 35.0, brightness: 0.92, saturation: 0.85}
  map_view: {off_nadir_deg: 8.0, azimuth_deg: 170.0}
- name: t3d_suburb_lakes
  origin_lat: 47.0502
  origin_lon: 8.3093
  size_m: [2200.0, 2200.0]
  gsd_m: 0.5
  terrain: {base_height_m: 600.0, wavelength_m: 900.0, relief_m: 40.0}
  layout: {urban_fraction: 0.1, suburban_fraction: 0.5, water_fraction: 0.08}
  osm: {completeness: 0.9}
  frame_appearance: {season: summer, sun_azimuth_deg: 280.0, sun_elevation_deg: 45.0, brightness: 0.92, saturation: 0.85}
  map_view: {off_nadir_deg: 12.0, azimuth_deg: 300.0}
- name: t3d_industrial
  origin_lat: 51.2277
  origin_lon: 6.7735
  size_m: [2000.0, 2000.0]
  gsd_m: 0.5
  terrain: {base_height_m: 660.0, wavelength_m: 900.0, relief_m: 15.0}
  layout:
    urban_fraction: 0.45
    suburban_fraction: 0.15
    water_fraction: 0.02
    urban_height_m: [6.0, 12.0, 35.0]
    building_coverage: 0.7
    block_size_m: [90.0, 180.0]
  osm: {completeness: 0.8}
  frame_appearance: {season: winter, sun_azimuth_deg: 170.0, sun_elevation_deg: 25.0, brightness: 0.92, saturation: 0.85}
  map_view: {off_nadir_deg: 10.0, azimuth_deg: 20.0}
- name: t3d_sparse_rural
  origin_lat: 48.7758
  origin_lon: 9.1829
  size_m: [2400.0, 2400.0]
  gsd_m: 0.5
  terrain: {base_height_m: 720.0, wavelength_m: 1500.0, relief_m: 55.0}
  layout:
    urban_fraction: 0.04
    suburban_fraction: 0.16
    water_fraction: 0.04
    forest_fraction: 0.35
    block_size_m: [100.0, 220.0]
  osm: {completeness: 0.95}
  frame_appearance: {season: autumn, sun_azimuth_deg: 240.0, sun_elevation_deg: 30.0, brightness: 0.92, saturation: 0.85}
  map_view: {off_nadir_deg: 6.0, azimuth_deg: 220.0}
flights:
- name: t3d_f01
  site: t3d_dense_core
  pattern: spline
  length_m: 2500.0
  altitude_agl_m: [60.0, 120.0]
  speed_mps: [5.0, 9.0]
  off_nadir_deg: 0.0
- name: t3d_f02
  site: t3d_dense_core
  pattern: lawnmower
  length_m: 3500.0
  altitude_agl_m: [100.0, 160.0]
  speed_mps: [8.0, 12.0]
  off_nadir_deg: 0.0
  heading_deg: 30.0
- name: t3d_f03
  site: t3d_dense_core
  pattern: loop
  length_m: 2000.0
  altitude_agl_m: [80.0, 140.0]
  speed_mps: [6.0, 10.0]
  off_nadir_deg: 5.0
- name: t3d_f04
  site: t3d_old_town
  pattern: spline
  length_m: 3000.0
  altitude_agl_m: [120.0, 200.0]
  speed_mps: [8.0, 13.0]
  off_nadir_deg: 0.0
- name: t3d_f05
  site: t3d_old_town
  pattern: loop
  length_m: 2500.0
  altitude_agl_m: [70.0, 110.0]
  speed_mps: [5.0, 8.0]
  off_nadir_deg: 0.0
- name: t3d_f06
  site: t3d_mixed_river
  pattern: spline
  length_m: 4000.0
  altitude_agl_m: [150.0, 300.0]
  speed_mps: [10.0, 15.0]
  off_nadir_deg: 0.0
- name: t3d_f07
  site: t3d_mixed_river
  pattern: lawnmower
  length_m: 2500.0
  altitude_agl_m: [200.0, 260.0]
  speed_mps: [10.0, 14.0]
  off_nadir_deg: 0.0
  heading_deg: 120.0
- name: t3d_f08
  site: t3d_mixed_river
  pattern: spline
  length_m: 3000.0
  altitude_agl_m: [100.0, 180.0]
  speed_mps: [8.0, 12.0]
  off_nadir_deg: 10.0
- name: t3d_f09
  site: t3d_hills_town
  pattern: spline
  length_m: 3500.0
  altitude_agl_m: [150.0, 250.0]
  speed_mps: [9.0, 14.0]
  off_nadir_deg: 0.0
- name: t3d_f10
  site: t3d_hills_town
  pattern: loop
  length_m: 2500.0
  altitude_agl_m: [120.0, 200.0]
  speed_mps: [8.0, 12.0]
  off_nadir_deg: 0.0
- name: t3d_f11
  site: t3d_suburb_north
  pattern: lawnmower
  length_m: 3000.0
  altitude_agl_m: [80.0, 140.0]
  speed_mps: [7.0, 11.0]
  off_nadir_deg: 0.0
  heading_deg: 75.0
- name: t3d_f12
  site: t3d_suburb_north
  pattern: spline
  length_m: 2000.0
  altitude_agl_m: [60.0, 100.0]
  speed_mps: [5.0, 8.0]
  off_nadir_deg: 0.0
- name: t3d_f13
  site: t3d_suburb_lakes
  pattern: spline
  length_m: 3000.0
  altitude_agl_m: [120.0, 220.0]
  speed_mps: [9.0, 14.0]
  off_nadir_deg: 0.0
- name: t3d_f14
  site: t3d_suburb_lakes
  pattern: loop
  length_m: 2500.0
  altitude_agl_m: [100.0, 160.0]
  speed_mps: [8.0, 12.0]
  off_nadir_deg: 8.0
- name: t3d_f15
  site: t3d_industrial
  pattern: spline
  length_m: 2500.0
  altitude_agl_m: [80.0, 150.0]
  speed_mps: [7.0, 12.0]
  off_nadir_deg: 0.0
- name: t3d_f16
  site: t3d_industrial
  pattern: lawnmower
  length_m: 2500.0
  altitude_agl_m: [120.0, 180.0]
  speed_mps: [9.0, 13.0]
  off_nadir_deg: 0.0
  heading_deg: 0.0
- name: t3d_f17
  site: t3d_sparse_rural
  pattern: spline
  length_m: 4500.0
  altitude_agl_m: [200.0, 300.0]
  speed_mps: [11.0, 15.0]
  off_nadir_deg: 0.0
- name: t3d_f18
  site: t3d_sparse_rural
  pattern: loop
  length_m: 2000.0
  altitude_agl_m: [150.0, 240.0]
  speed_mps: [10.0, 14.0]
  off_nadir_deg: 0.0
- name: t3d_f19
  site: t3d_sparse_rural
  pattern: spline
  length_m: 2500.0
  altitude_agl_m: [100.0, 200.0]
  speed_mps: [8.0, 13.0]
  off_nadir_deg: 15.0
- name: t3d_f20
  site: t3d_hills_town
  pattern: lawnmower
  length_m: 2000.0
  altitude_agl_m: [60.0, 90.0]
  speed_mps: [5.0, 7.0]
  off_nadir_deg: 0.0
  heading_deg: 45.0
