# The demo: one site (1.4 km x 1.4 km, urban core to suburbs and fields), one flight of ~2 km,
# map-update frames at 1 Hz, 640x480. Simulates in well under 3 minutes on one core.
name: default
seed: 42
camera:
  width: 640
  height: 480
  hfov_deg: 70.0
  distortion: [-0.05, 0.01, 0.0, 0.0, 0.0]
sites:
  - name: demo_site
    origin_lat: 47.3980
    origin_lon: 8.5470
    size_m: [1400.0, 1400.0]
    gsd_m: 0.5
    terrain: {base_height_m: 470.0, relief_m: 35.0, wavelength_m: 1000.0}
    layout: {urban_fraction: 0.35, suburban_fraction: 0.35, water_fraction: 0.03, urban_height_m: [6.0, 18.0, 60.0]}
    osm: {completeness: 0.85, offset_sigma_m: 1.0}
flights:
  - name: demo_flight
    site: demo_site
    pattern: spline
    length_m: 2000.0
    altitude_agl_m: [100.0, 160.0]
    speed_mps: [8.0, 12.0]
    frame_rate_hz: 1.0
    vo_rate_hz: 0.0
    off_nadir_deg: 0.0
    gimbal_jitter_deg: 0.5
