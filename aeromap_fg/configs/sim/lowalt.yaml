# Low altitude over a coarse map: the real-imagery gap (issue 12). Frames 1000 x 562 px with
# f ~ 617 px (a consumer quadcopter) at 30-60 m above ground, so 5-10 cm per pixel, over a
# 0.5 m satellite map. The ground holds detail finer than the map (sim.detail: paving, grass,
# sand ripples, roof gravel and vents, vehicles), rendered at the ray hits; the map is that
# ground averaged to 0.5 m with a satellite's blur, noise and colour (another hour, haze,
# gamma, white balance). Low-texture ground (sand, water, grass), a few buildings, trees;
# the recorded heading (frames.csv heading_deg) is a half turn off on 25 % of the frames.
# One small site and one flight of about 50 frames: under 30 s of CPU (docs/simulator_lowalt.md).
name: lowalt
seed: 1212
camera:
  width: 1000
  height: 562
  hfov_deg: 78.0  # fx = fy = 617 px: 4.9 cm per pixel at 30 m, 9.7 cm at 60 m
  distortion: [-0.02, 0.004, 0.0, 0.0, 0.0]
sites:
  - name: lowalt_site
    origin_lat: 36.5271
    origin_lon: -6.2886
    size_m: [560.0, 560.0]
    gsd_m: 0.5
    terrain: {base_height_m: 52.0, relief_m: 4.0, wavelength_m: 500.0}
    layout:
      urban_fraction: 0.12
      suburban_fraction: 0.28
      water_fraction: 0.07
      forest_fraction: 0.12
      sand_fraction: 0.4
      block_size_m: [55.0, 100.0]
      urban_height_m: [5.0, 9.0, 18.0]
      suburban_height_m: [3.5, 8.0]
      tree_height_m: [4.0, 14.0]
    osm: {completeness: 0.85, vegetation_completeness: 0.9}
    fine_detail:
      enabled: true
      strength: 0.8
      vehicles_per_100m2: 0.4
      map_vehicle_keep: 0.6
      map_supersample: 4
      map_psf_sigma_px: 0.5
      map_noise_sigma: 1.0
    # the satellite: 6 deg off nadir (low roofs lean 0.5-2 m off their footprints), an earlier
    # hour (sun 25 deg round, 10 deg higher: other shadows), light haze, a flatter tone curve,
    # cooler balance, less saturated. Chosen by a probe (docs/simulator_lowalt.md): plain SIFT
    # against the map rendered from the true pose keeps a median of 12-13 correct inliers
    map_view: {off_nadir_deg: 6.0, azimuth_deg: 200.0}
    map_appearance:
      season: summer
      sun_azimuth_deg: 220.0
      sun_elevation_deg: 50.0
      white_balance: [0.97, 1.0, 1.03]
      saturation: 0.92
      gamma: 1.08
      haze: 0.04
    # the UAV camera: afternoon light, warm, a little more saturated
    frame_appearance:
      season: summer
      sun_azimuth_deg: 245.0
      sun_elevation_deg: 40.0
      brightness: 0.95
      saturation: 1.05
      white_balance: [1.04, 1.0, 0.95]
flights:
  - name: lowalt_flight
    site: lowalt_site
    pattern: spline
    length_m: 300.0
    altitude_agl_m: [30.0, 60.0]
    speed_mps: [5.0, 7.0]
    frame_rate_hz: 1.0
    vo_rate_hz: 0.0
    gimbal_jitter_deg: 0.5
    metadata_heading: true
    metadata_heading_sigma_deg: 2.0
    heading_flip_fraction: 0.25
