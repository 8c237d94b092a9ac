name: h3_tune2
seed: 2024
camera:
  width: 640
  height: 480
  hfov_deg: 70.0
  distortion:
  - -0.05
  - 0.01
  - 0.0
  - 0.0
  - 0.0
flight_defaults:
  frame_rate_hz: 1.0
  vo_rate_hz: 0.0
  gimbal_jitter_deg: 0.5
  write_depth: true
sites:
- name: tune_rural2
  origin_lat: 48.7758
  origin_lon: 9.1829
  size_m:
  - 2000.0
  - 2000.0
  gsd_m: 0.5
  terrain:
    base_height_m: 720.0
    wavelength_m: 1500.0
    relief_m: 55.0
  layout:
    urban_fraction: 0.04
    suburban_fraction: 0.16
    water_fraction: 0.04
    forest_fraction: 0.35
    block_size_m:
    - 100.0
    - 220.0
  osm:
    completeness: 0.95
  frame_appearance:
    season: autumn
    sun_azimuth_deg: 240.0
    sun_elevation_deg: 30.0
    brightness: 0.92
    saturation: 0.85
  map_view:
    off_nadir_deg: 6.0
    azimuth_deg: 220.0
flights:
- name: tune_r3
  site: tune_rural2
  pattern: spline
  length_m: 2500.0
  altitude_agl_m:
  - 200.0
  - 300.0
  speed_mps:
  - 11.0
  - 15.0
  off_nadir_deg: 0.0
- name: tune_r4
  site: tune_rural2
  pattern: lawnmower
  length_m: 2000.0
  altitude_agl_m:
  - 150.0
  - 240.0
  speed_mps:
  - 10.0
  - 14.0
  off_nadir_deg: 0.0
  heading_deg: 60.0
