# rhposd configuration: the paper's rig.
# An EBZ200S boom-type roadheader with three 16-line GUL50 units bolted on the left, centre and right
# of the roof plate, looking back at a 30 cm sphere hung from the roof centre line behind the
# machine, and a SIRIUS-F002 fibre-optic strapdown INS in the INS box, parallel to the body.
# Frames and angle conventions: body B is X right, Y forward, Z up, origin at the centre of the
# machine's main frame; eq. 2 angles (yaw, pitch, roll) in degrees; lengths in metres.
# Every key is listed with its default where the rig does not need another value.
# `rhposd --config FILE --check` validates a file and prints every key it resolved.
# Every section below must be present (an empty one as `name: {}` takes every default); a key
# written without a value is an error, not its default; the file is at most 1 MiB.

survey:
  tunnel:                         # the mine survey of the tunnel axis (+Y toward the cutting face)
    azimuth_deg: 270.13           # heading of +Y, clockwise from north (the paper's test tunnel)
    grade_deg: 0.02               # pitch of +Y, rising positive
    cross_fall_deg: 0.25          # roll of the tunnel cross-section
  targets:                        # surveyed spheres; the first centre is the tunnel origin
    - id: 1
      latitude_deg: 34.2641234    # WGS-84 latitude of the sphere centre
      longitude_deg: 108.9412345  # WGS-84 longitude
      altitude_m: 412.35          # ellipsoidal height

target:
  radius_m: 0.15                  # 30 cm diameter sphere: at least two laser lines hit it

lidar:
  receive_buffer_bytes: 8388608   # SO_RCVBUF per unit socket
  units:
    # The units spin about their Z axis; yaw 180 looks back along -Y of the body. The pitches differ by
    # 2/3 degree so the three units' rings interleave on the target (2 degree ring spacing / 3).
    - name: left
      profile: gu16               # firing timing: gu16 (GUL50 family) or vlp16
      bind_address: 0.0.0.0       # local address of the UDP socket
      port: 2368                  # UDP destination port of this unit
      source_address: 127.0.0.1   # the unit's own IPv4 address, e.g. 192.168.1.201 on the machine;
                                  # 127.0.0.1 for the simulator. Other senders are dropped and counted
      source_port: 0              # the unit's sending UDP port when it is fixed; 0: any
      cut_angle_deg: 0            # a revolution ends when the azimuth passes this angle
      return_mode: strongest      # strongest, last or dual (returns kept in dual mode)
      position_m: [-0.80, -3.00, 1.00]   # optical centre in the body frame
      rotation_deg: {yaw: 180.0, pitch: 9.333, roll: 0.0}   # R_L_B by eq. 2
      elevation_deg: []           # 16 per-laser elevations by laser id; empty: the standard table
      azimuth_offset_deg: 0.0     # added to every azimuth (calibration)
      distance_offset_m: 0.0      # added to every nonzero range (calibration)
      silence_timeout_s: 0.5      # no packet this long: the unit is reported quiet
    - name: centre
      profile: gu16
      bind_address: 0.0.0.0
      port: 3368
      source_address: 127.0.0.1
      cut_angle_deg: 0
      return_mode: strongest
      position_m: [0.00, -3.10, 1.05]
      rotation_deg: {yaw: 180.0, pitch: 10.0, roll: 0.0}
      elevation_deg: []
      azimuth_offset_deg: 0.0
      distance_offset_m: 0.0
      silence_timeout_s: 0.5
    - name: right
      profile: gu16
      bind_address: 0.0.0.0
      port: 4368
      source_address: 127.0.0.1
      cut_angle_deg: 0
      return_mode: strongest
      position_m: [0.80, -3.00, 1.00]
      rotation_deg: {yaw: 180.0, pitch: 10.667, roll: 0.0}
      elevation_deg: []
      azimuth_offset_deg: 0.0
      distance_offset_m: 0.0
      silence_timeout_s: 0.5

ins:
  device: /dev/ttyUSB0            # serial device of the INS
  baud: 460800                    # 9600-921600, 8N1; 100 Hz of $GPFPD + $GTIMU needs 252 942 or more
  protocol: gpfpd                 # gpfpd ($GPFPD and $GTIMU) or nmea (GGA + PASHR)
  position_m: [0.50, 1.00, 0.20]  # lever arm: INS origin in the body frame
  rotation_deg: {yaw: 0.0, pitch: 0.0, roll: 0.0}   # mounting misalignment R_I_B (the INS is parallel to the body)
  flip_pitch: false               # negate the INS pitch (units differ in sign)
  flip_roll: false                # negate the INS roll
  expected_rate_hz: 100           # navigation sentence rate
  timeout_s: 0.5                  # no sample this long: INS lost
  use_imu: true                   # read $GTIMU raw IMU (needed by fusion mode strapdown)
  transport: serial               # serial, or modbus_tcp (SIRIUS-F002SP registers, layout unconfirmed)
  modbus_tcp:                     # used with transport modbus_tcp, polled at expected_rate_hz
    address: 192.168.1.20         # IP address of the INS
    port: 502                     # Modbus TCP port
    unit_id: 1                    # Modbus unit id of the INS
    response_timeout_s: 0.2       # a poll without reply fails after this
  plausibility:                   # samples no roadheader motion explains are refused (docs/faults.md, Security)
    enabled: true                 # false: every well-formed sample is fed to fusion
    max_speed_mps: 1.0            # reported speed above this: refused
    max_acceleration_mps2: 15.0   # velocity change per second above this (vibration included): refused
    max_angular_rate_dps: 60.0    # heading, pitch or roll change per second above this: refused
    position_noise_m: 0.05        # position step allowed beyond max_speed_mps x dt (rounding, jitter)
    velocity_noise_mps: 0.05      # velocity step allowed beyond max_acceleration_mps2 x dt
    attitude_noise_deg: 0.5       # attitude step allowed beyond max_angular_rate_dps x dt
    consistency_window_s: 1.0     # position change against the integrated velocity over this (0: off)
    max_velocity_mismatch_m: 0.1  # ... differing by more than this: refused
    step_confirm_s: 0.3           # refused samples consistent with each other this long: a persistent step
    max_step_m: 1.0               # a persistent step is taken up only when the fixes move the estimate at most this
    max_step_attitude_deg: 2.0    # ... and its attitude step is at most this
    step_timeout_s: 10.0          # unconfirmed this long (no fixes): taken up as an INS jump, if within the two above
    restart_after_silence_s: 1.0  # after an INS silence this long, a sample off the old track starts a new one (INS jump)

body:
  reference_point_m: [0.0, -4.8, -0.9]   # published point: the tail "second origin" of the paper's tests

perception:
  mode: refined                   # paper (docs/method.md steps 1-5) or refined (ours)
  wall_gate_m: 0.3                # paper: drop points within 0.3 m of walls, roof, floor
  min_range_m: 0.5                # closer returns are dust or the machine
  max_range_m: 20.0               # farther returns are dropped
  ring_eps_m: 0.08                # DBSCAN radius along a ring
  ring_min_points: 3              # DBSCAN core size along a ring
  ring_max_circle_radius_m: 0.3   # flatter ring arcs (walls, duct, cables) are dropped
  ring_min_circle_radius_m: 0.03  # tighter ring arcs are dropped
  cluster_eps_m: 0.3              # paper: DBSCAN radius = target diameter
  cluster_min_points: 4           # fewest points of a sphere candidate
  sphere_j_m: 0.03                # eq. 7 threshold J on the mean radial residual
  radius_tolerance_m: 0.05        # allowed |fitted radius - radius|
  range_noise_m: 0.02             # range noise sigma, for the fix covariance
  ransac_inlier_m: 0.04           # MSAC inlier band of the known-radius fit
  ransac_iterations: 64           # MSAC hypotheses per candidate
  tracking_gate_m: 0.6            # search radius around the predicted target centre
  max_rms_residual_m: 0.05        # a worse sphere fit is a look-alike
  motion_compensation: true       # bring target points to one time with the INS motion
  tracking: true                  # search around the predicted target first
  target_pairs: true              # after a fix, look for a second surveyed target in the same frame (heading)
  min_rings: 2                    # fewest distinct scan lines on a refined fix
  isolation_shell_m: 0.35         # a hung target has nothing this far beyond its surface but its wire
  max_shell_fraction: 0.1         # more points in that shell per target point mark a look-alike
  track_lost_s: 1.0               # no fix this long: the track is dropped and re-acquired
  track_acquire_frames: 2         # consistent fixes before a new track publishes
  unit_check: true                # compare each unit's own sphere centre with the other units'
  unit_moved_after_s: 1.0         # a unit disagreeing this long is flagged moved and left out of the fixes
  unit_disagreement_floor_m: 0.02  # a unit's disagreement below this never counts
  body_mask:                      # the machine's own body in the units' view (body frame boxes)
    - min_m: [-1.4, -5.2, -1.0]
      max_m: [1.4, 5.2, 0.85]

fusion:
  mode: full                      # paper (12 states at the LiDAR rate), full (ours) or strapdown (raw IMU)
  accel_correlation_time_s: 60.0  # T_c of the Gauss-Markov acceleration error (tau = -1/T_c)
  accel_error_sigma_mps2: 0.0002  # driving noise of the acceleration error
  accel_bias_sigma_mps2: 0.0005   # initial std of the constant acceleration bias
  velocity_error_sigma_mps_per_sqrt_s: 0.001  # full mode: random walk of the INS velocity error
  initial_position_sigma_m: 0.3   # initial position std: the INS at start-up; also the first fix's gate
  initial_velocity_sigma_mps: 0.01  # initial velocity std
  fix_sigma_m: 0.02               # fix std when perception gives no covariance (paper mode)
  fix_attitude_sigma_deg: 0.03    # INS attitude error; a fix moves by range x angle (added to R)
  fix_sigma_floor_m: 0.002        # added to every fix's std in R (extrinsics, timing)
  ins_position_smoothing_s: 1.0   # full mode: $GPFPD rounds the position to ~1 cm; averaged this long with the INS velocity
  attitude_error_sigma_deg: 0.05  # full mode: initial std of the INS attitude error state
  attitude_error_walk_deg_per_sqrt_s: 0.0001  # full mode: its random walk
  attitude_noise_deg: 0.01        # full mode: white noise of each INS attitude sample (in the published attitude's std)
  target_pair_heading: true       # full mode: two surveyed targets in one frame measure the INS heading error
  target_survey_sigma_m: 0.002    # std per axis of each surveyed target centre against the others
  tilt_sigma_mps2: 0.005          # full mode: accelerometer tilt check, std of a 0.1 s mean specific force (0: off)
  gate_chi2: 11.34                # innovation gate, chi-square 3 dof at 99 %
  history_s: 1.0                  # INS samples and states kept for delayed fixes
  fix_timeout_s: 1.0              # no fix this long: dead reckoning, flagged
  ins_timeout_s: 0.5              # no INS sample this long: INS lost, flagged
  valid_max_pose_age_s: 0.05      # a pose goes out fused valid only while its INS sample is at most this old
  gyro_noise_dps_per_sqrt_hz: 0.001       # strapdown: gyro white noise
  accel_noise_mps2_per_sqrt_hz: 0.0005    # strapdown: accelerometer white noise
  gyro_bias_sigma_dps: 0.002      # strapdown: initial gyro bias std
  accel_bias_walk_mps2_per_sqrt_s: 0.00001  # strapdown: accelerometer bias instability
  gyro_bias_walk_dps_per_sqrt_s: 0.00001    # strapdown: gyro bias instability
  zupt_speed_mps: 0.005           # strapdown: below this the machine stands still
  zupt_sigma_mps: 0.002           # strapdown: zero-velocity update std
  imu_device_time: true           # strapdown/tilt: integrate $GTIMU over its own time stamps, never receive jitter
  ins_device_time: true           # $GPFPD stamped with its own time (mapped to the host clock), not on receipt
  handover_relax_mps: 0.01        # a target re-anchored at a handover returns to its survey this fast
  target_watch: true              # a target pushed while the machine stands is flagged disturbed
  target_disturbed_m: 0.03        # the fixes moving this far while the INS stands: target disturbed

outputs:
  modbus:
    enabled: true
    address: 0.0.0.0              # TCP listen address
    port: 502                     # Modbus TCP port
    unit_id: 1                    # unit (slave) id
    float_word_order: abcd        # abcd (high word first) or cdab
    max_clients: 32               # simultaneous TCP clients
    max_clients_per_address: 4    # simultaneous TCP clients from one IP address
    idle_timeout_s: 10.0          # a silent client is dropped after this
    indication_timeout_s: 0.5     # a half frame is abandoned after this
    writes_enabled: false         # true: the controller may select the target / request re-initialisation
    readers: []                   # controllers that always get a slot: addresses or networks, e.g. [10.0.0.5, 10.0.1.0/24]
    writers: []                   # as readers, and only they may write; empty: any client, once writes_enabled
    rtu:
      device: ""                  # RS-485 serial device; empty: no RTU
      baud: 19200
      parity: N                   # N, E or O
      data_bits: 8
      stop_bits: 1
  can:
    enabled: true
    interface: can0               # SocketCAN interface
    base_id: 0x300                # first 11-bit frame id (docs/rhpos.dbc)
    rate_hz: 50                   # cyclic frame rate
    fd: false                     # CAN FD frames
    pcap_path: ""                 # also write every frame to this pcap; empty: none (tests, demos)

logging:
  level: info                     # trace, debug, info, warn, error, critical, off
  repeat_interval_s: 5.0          # repeats of one message are summarised this often

realtime:                         # needs CAP_SYS_NICE / CAP_IPC_LOCK; runs without and logs it
  mlockall: false
  lidar: {priority: 0, cpu: -1}   # SCHED_FIFO priority (0: normal scheduler), CPU (-1: any)
  ins: {priority: 0, cpu: -1}
  perception: {priority: 0, cpu: -1}
  fusion: {priority: 0, cpu: -1}
  modbus: {priority: 0, cpu: -1}
  can: {priority: 0, cpu: -1}

status:
  socket_path: /run/rhposd/status.sock   # unix socket read by `rhpos status`
  log_period_s: 10.0              # health line period in the log

# The black box: every input (LiDAR datagrams, INS sentences, with receive times), the controller's
# commands and every published pose, as run folders `rhpos replay` reads (docs/formats.md). Three
# units take about 3 MiB/s, so 2048 MiB keeps about the last 11 minutes.
recording:
  enabled: false
  directory: /var/lib/rhpos/blackbox   # the package's state folder (systemd StateDirectory)
  segment_s: 300                  # a new run folder this often [10..86400 s]
  max_total_mib: 2048             # the oldest folders go to keep all within this [32..1048576 MiB]
  min_free_mib: 512               # recording pauses rather than leave less free [0..1048576 MiB]

# A reload (SIGHUP, `systemctl reload rhposd`) that would move an endpoint or change who may talk
# to the daemon (Modbus address, port, RTU device, writes_enabled, readers or writers, the CAN
# interface, the status socket, the black box, the INS device or address, a LiDAR unit's bind
# address, port or source) is refused unless the new file says true here. Set it for the one
# reload that moves them, then set it back.
allow_reload_of_endpoints: false
