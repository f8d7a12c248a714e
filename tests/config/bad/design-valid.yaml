# The smallest valid configuration with a design (docs/guidance.md): a seed for the configuration
# fuzzer, whose every loaded file must print and load again to the same values.
survey:
  tunnel: {azimuth_deg: 270.13, grade_deg: 0.02, cross_fall_deg: 0.25}
  targets:
    - {id: 1, latitude_deg: 34.2641234, longitude_deg: 108.9412345, altitude_m: 412.35}
lidar:
  units:
    - name: centre
      port: 2368
      source_address: 127.0.0.1
target: {}
ins: {}
body: {}
perception: {}
fusion: {}
outputs: {}
logging: {}
realtime: {}
status: {}
design:
  enabled: true
  start_y_m: -2
  start_bearing_deg: 1.5
  start_chainage_m: 1200
  horizontal:
    - {type: line, length_m: 20}
    - {type: clothoid, length_m: 30, start_radius_m: 0, end_radius_m: 120}
    - {type: arc, length_m: 40, radius_m: 120}
    - {type: clothoid, length_m: 30, start_radius_m: 120, end_radius_m: -80}
    - {type: arc, length_m: 12.5, radius_m: -80}
    - {type: clothoid, length_m: 25, start_radius_m: -80, end_radius_m: 0}
    - {type: line, length_m: 50}
  vertical:
    - {chainage_m: 1200, elevation_m: -2.9}
    - {chainage_m: 1300, elevation_m: -1.9, curve_length_m: 40}
    - {chainage_m: 1500, elevation_m: -2.9}
