survey:
  tunnel: {azimuth_deg: 270.13, grade_deg: 0.02, cross_fall_deg: 0.25}
  targets:
    - {id: 1, latitude_deg: 34.2641234, longitude_deg: 108.9412345, altitude_m: 412.35}
lidar:
  units:
    - name: centre
      port: twenty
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
