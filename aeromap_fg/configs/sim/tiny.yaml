# A few seconds: one small site, one short flight, a handful of small frames (tests).
name: tiny
seed: 7
camera:
  width: 320
  height: 240
  hfov_deg: 70.0
  distortion: [-0.04, 0.005, 0.0, 0.0, 0.0]
sites:
  - name: tiny_site
    origin_lat: 47.3769
    origin_lon: 8.5417
    size_m: [600.0, 600.0]
    gsd_m: 0.5
    terrain: {base_height_m: 450.0, relief_m: 15.0, wavelength_m: 400.0}
    layout: {urban_fraction: 0.45, suburban_fraction: 0.35, water_fraction: 0.0, block_size_m: [60.0, 110.0]}
    osm: {completeness: 0.8}
flights:
  - name: tiny_flight
    site: tiny_site
    pattern: spline
    length_m: 260.0
    altitude_agl_m: [70.0, 90.0]
    speed_mps: [8.0, 10.0]
    frame_rate_hz: 0.25
    vo_rate_hz: 0.5
    gnss: {rate_hz: 1.0}
