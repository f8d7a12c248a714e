survey:                                       # mine survey of tunnel and targets
  tunnel:                                     # surveyed tunnel axis (frames.md)
    azimuth_deg: 270.13                       # heading of the tunnel +Y, clockwise from north [deg]
    grade_deg: 0.02                           # pitch of the tunnel +Y, rising positive [deg]
    cross_fall_deg: 0.25                      # roll of the tunnel [deg]
  targets:                                    # surveyed sphere targets; the first centre is the tunnel origin
    - id: 1                                   # target id published with the pose
      latitude_deg: 34.2641234                # WGS-84 latitude of the sphere centre [deg]
      longitude_deg: 108.9412345              # WGS-84 longitude [deg]
      altitude_m: 412.35                      # ellipsoidal height [m]
target:                                       # the sphere target
  radius_m: 0.15                              # sphere target radius [m]
lidar:                                        # LiDAR units (GUL50 family, Velodyne-compatible packets)
  units:                                      # the LiDAR units
    - name: "left"                            # unit name used in logs and status
      profile: gu16                           # firing-timing profile (formats.md) [gu16|vlp16]
      bind_address: "0.0.0.0"                 # local address the UDP socket binds
      port: 2368                              # UDP destination port of this unit
      source_address: "127.0.0.1"             # IPv4 address the unit sends from
      cut_angle_deg: 0                        # azimuth at which a revolution ends [deg]
      return_mode: strongest                  # returns kept when the unit sends dual returns [strongest|last|dual]
      position_m: [-0.8, -3, 1]               # optical centre in the body frame [m]
      rotation_deg:                           # R_L_B by eq. 2; a unit looking backward has yaw 180
        yaw: 180                              # eq. 2 yaw of the sensor relative to the body [deg]
        pitch: 9.333                          # eq. 2 pitch [deg]
        roll: 0                               # eq. 2 roll [deg]
      elevation_deg: []                       # per-laser elevation by laser id; empty: the formats.md table [deg]
      azimuth_offset_deg: 0                   # added to every azimuth [deg]
      distance_offset_m: 0                    # added to every nonzero range [m]
      silence_timeout_s: 0.5                  # no packet this long: unit reported quiet [s]
    - name: "centre"                          # unit name used in logs and status
      profile: gu16                           # firing-timing profile (formats.md) [gu16|vlp16]
      bind_address: "0.0.0.0"                 # local address the UDP socket binds
      port: 3368                              # UDP destination port of this unit
      source_address: "127.0.0.1"             # IPv4 address the unit sends from
      cut_angle_deg: 0                        # azimuth at which a revolution ends [deg]
      return_mode: strongest                  # returns kept when the unit sends dual returns [strongest|last|dual]
      position_m: [0, -3.1, 1.05]             # optical centre in the body frame [m]
      rotation_deg:                           # R_L_B by eq. 2; a unit looking backward has yaw 180
        yaw: 180                              # eq. 2 yaw of the sensor relative to the body [deg]
        pitch: 10                             # eq. 2 pitch [deg]
        roll: 0                               # eq. 2 roll [deg]
      elevation_deg: []                       # per-laser elevation by laser id; empty: the formats.md table [deg]
      azimuth_offset_deg: 0                   # added to every azimuth [deg]
      distance_offset_m: 0                    # added to every nonzero range [m]
      silence_timeout_s: 0.5                  # no packet this long: unit reported quiet [s]
    - name: "right"                           # unit name used in logs and status
      profile: gu16                           # firing-timing profile (formats.md) [gu16|vlp16]
      bind_address: "0.0.0.0"                 # local address the UDP socket binds
      port: 4368                              # UDP destination port of this unit
      source_address: "127.0.0.1"             # IPv4 address the unit sends from
      cut_angle_deg: 0                        # azimuth at which a revolution ends [deg]
      return_mode: strongest                  # returns kept when the unit sends dual returns [strongest|last|dual]
      position_m: [0.8, -3, 1]                # optical centre in the body frame [m]
      rotation_deg:                           # R_L_B by eq. 2; a unit looking backward has yaw 180
        yaw: 180                              # eq. 2 yaw of the sensor relative to the body [deg]
        pitch: 10.667                         # eq. 2 pitch [deg]
        roll: 0                               # eq. 2 roll [deg]
      elevation_deg: []                       # per-laser elevation by laser id; empty: the formats.md table [deg]
      azimuth_offset_deg: 0                   # added to every azimuth [deg]
      distance_offset_m: 0                    # added to every nonzero range [m]
      silence_timeout_s: 0.5                  # no packet this long: unit reported quiet [s]
  receive_buffer_bytes: 8388608               # SO_RCVBUF per unit
ins:                                          # the strapdown INS on its serial line
  device: "/dev/ttyUSB0"                      # serial device of the INS
  baud: 460800                                # serial baud rate
  protocol: gpfpd                             # gpfpd: $GPFPD/$GTIMU; nmea: GGA + PASHR [gpfpd|nmea]
  position_m: [0.5, 1, 0.2]                   # lever arm: INS origin in the body frame [m]
  rotation_deg:                               # R_I_B mounting misalignment by eq. 2
    yaw: 0                                    # eq. 2 yaw of the sensor relative to the body [deg]
    pitch: 0                                  # eq. 2 pitch [deg]
    roll: 0                                   # eq. 2 roll [deg]
  flip_pitch: false                           # negate the INS pitch
  flip_roll: false                            # negate the INS roll
  expected_rate_hz: 100                       # navigation sentence rate [Hz]
  timeout_s: 0.5                              # no sample this long: INS lost [s]
  use_imu: true                               # read $GTIMU raw IMU sentences (strapdown mode)
  transport: serial                           # serial: sentences on device; modbus_tcp: SIRIUS-F002SP registers (unconfirmed layout) [serial|modbus_tcp]
  modbus_tcp:                                 # the INS over Modbus TCP, polled at expected_rate_hz (transport modbus_tcp)
    address: "192.168.1.20"                   # IP address of the INS
    port: 502                                 # Modbus TCP port
    unit_id: 1                                # Modbus unit id of the INS
    response_timeout_s: 0.2                   # a poll without reply fails after this [s]
body:                                         # the machine body
  reference_point_m: [0, -4.8, -0.9]          # published point in the body frame [m]
perception:                                   # target extraction
  mode: refined                               # paper: method.md steps 1-5; refined: ours [paper|refined]
  wall_gate_m: 0.3                            # drop points this close to walls, roof, floor [m]
  min_range_m: 0.5                            # closer returns are dropped [m]
  max_range_m: 20                             # farther returns are dropped [m]
  ring_eps_m: 0.08                            # DBSCAN radius along a ring [m]
  ring_min_points: 3                          # DBSCAN core size along a ring
  ring_max_circle_radius_m: 0.3               # flatter ring arcs are not the target [m]
  ring_min_circle_radius_m: 0.03              # tighter ring arcs are not the target [m]
  cluster_eps_m: 0.3                          # DBSCAN radius of merged candidates (paper: the diameter) [m]
  cluster_min_points: 4                       # fewest points of a sphere candidate
  sphere_j_m: 0.03                            # eq. 7 threshold J [m]
  radius_tolerance_m: 0.05                    # allowed |fitted radius - radius| [m]
  range_noise_m: 0.02                         # range noise sigma for the fix covariance [m]
  ransac_inlier_m: 0.04                       # MSAC inlier band [m]
  ransac_iterations: 64                       # MSAC hypotheses per candidate
  tracking_gate_m: 0.6                        # search radius around the predicted centre [m]
  max_rms_residual_m: 0.05                    # worse fits are look-alikes [m]
  motion_compensation: true                   # bring target points to one time with the INS motion
  tracking: true                              # search around the predicted target first
  min_rings: 2                                # fewest distinct scan lines on a refined fix
  isolation_shell_m: 0.35                     # a hung target has nothing this far beyond its surface but its wire [m]
  max_shell_fraction: 0.1                     # more points in that shell per target point mark a look-alike
  track_lost_s: 1                             # no fix this long: the track is dropped and re-acquired [s]
  track_acquire_frames: 2                     # consistent fixes before a new track publishes
  body_mask:                                  # boxes of the machine's own body; points inside are dropped
    - min_m: [-1.4, -5.2, -1]                 # box corner in the body frame [m]
      max_m: [1.4, 5.2, 0.85]                 # opposite corner [m]
fusion:                                       # error-state Kalman filter
  mode: full                                  # paper: 12-state at the LiDAR rate; full: ours; strapdown: raw IMU [paper|full|strapdown]
  accel_correlation_time_s: 60                # T_c of the Gauss-Markov acceleration error [s]
  accel_error_sigma_mps2: 0.0002              # driving noise of the acceleration error [m/s^2]
  accel_bias_sigma_mps2: 0.0005               # initial std of the constant bias [m/s^2]
  velocity_error_sigma_mps_per_sqrt_s: 0.001  # full mode: random walk of the INS velocity error [m/s/sqrt(s)]
  initial_position_sigma_m: 0.5               # initial position std [m]
  initial_velocity_sigma_mps: 0.05            # initial velocity std [m/s]
  fix_sigma_m: 0.02                           # fix std when perception gives none [m]
  fix_attitude_sigma_deg: 0.03                # INS attitude error; moves a fix by range x angle, added to R [deg]
  fix_sigma_floor_m: 0.002                    # added to every fix's std in R (extrinsics, timing) [m]
  gate_chi2: 11.34                            # innovation gate, chi-square 3 dof (11.34 = 99 %)
  history_s: 1                                # history kept for delayed fixes [s]
  fix_timeout_s: 1                            # no fix this long: dead reckoning [s]
  ins_timeout_s: 0.5                          # no INS sample this long: INS lost [s]
  gyro_noise_dps_per_sqrt_hz: 0.001           # strapdown gyro white noise [deg/s/sqrt(Hz)]
  accel_noise_mps2_per_sqrt_hz: 0.0005        # strapdown accelerometer white noise [m/s^2/sqrt(Hz)]
  gyro_bias_sigma_dps: 0.002                  # strapdown initial gyro bias std [deg/s]
  accel_bias_walk_mps2_per_sqrt_s: 1e-05      # strapdown accelerometer bias instability [m/s^2/sqrt(s)]
  gyro_bias_walk_dps_per_sqrt_s: 1e-05        # strapdown gyro bias instability [deg/s/sqrt(s)]
  zupt_speed_mps: 0.005                       # below this the machine stands still [m/s]
  zupt_sigma_mps: 0.002                       # zero-velocity update std [m/s]
  handover_relax_mps: 0.01                    # a target re-anchored at a handover moves back to its survey this fast [m/s]
outputs:                                      # what the daemon publishes
  modbus:                                     # Modbus server for the cutting controller (docs/modbus.md)
    enabled: true                             # serve the pose over Modbus
    address: "0.0.0.0"                        # TCP listen address
    port: 502                                 # TCP port (502 is the standard)
    unit_id: 1                                # Modbus unit (slave) id
    float_word_order: abcd                    # float32 word order [abcd|cdab]
    max_clients: 32                           # simultaneous TCP clients
    idle_timeout_s: 10                        # a silent client is dropped after this [s]
    indication_timeout_s: 0.5                 # a half frame is abandoned after this [s]
    writes_enabled: true                      # controller may write the command registers (docs/modbus.md)
    rtu:                                      # Modbus RTU on a serial line
      device: ""                              # RS-485 serial device; empty: no RTU
      baud: 19200                             # serial baud rate
      parity: "N"                             # N, E or O
      data_bits: 8                            # serial data bits
      stop_bits: 1                            # serial stop bits
  can:                                        # CAN publisher for the machine PLC (docs/rhpos.dbc)
    enabled: true                             # publish the pose over CAN
    interface: "can0"                         # SocketCAN interface
    base_id: 768                              # first 11-bit frame id (docs/rhpos.dbc)
    rate_hz: 50                               # cyclic frame rate [Hz]
    fd: false                                 # send CAN FD frames
    pcap_path: ""                             # also write every frame to this pcap (tshark reads it); empty: none
logging:                                      # logging
  level: "info"                               # trace, debug, info, warn, error, critical or off
  repeat_interval_s: 5                        # repeats of a message are summarised this often [s]
realtime:                                     # real-time scheduling (needs CAP_SYS_NICE; runs without, and logs it)
  mlockall: false                             # lock all memory (needs CAP_IPC_LOCK)
  lidar:
    priority: 0                               # SCHED_FIFO priority; 0: normal scheduler
    cpu: -1                                   # CPU to pin the thread to; -1: any
  ins:
    priority: 0                               # SCHED_FIFO priority; 0: normal scheduler
    cpu: -1                                   # CPU to pin the thread to; -1: any
  perception:
    priority: 0                               # SCHED_FIFO priority; 0: normal scheduler
    cpu: -1                                   # CPU to pin the thread to; -1: any
  fusion:
    priority: 0                               # SCHED_FIFO priority; 0: normal scheduler
    cpu: -1                                   # CPU to pin the thread to; -1: any
  modbus:
    priority: 0                               # SCHED_FIFO priority; 0: normal scheduler
    cpu: -1                                   # CPU to pin the thread to; -1: any
  can:
    priority: 0                               # SCHED_FIFO priority; 0: normal scheduler
    cpu: -1                                   # CPU to pin the thread to; -1: any
status:                                       # health reporting
  socket_path: "/run/rhposd/status.sock"      # unix socket that `rhpos status` reads
  log_period_s: 10                            # health line period in the log [s]
