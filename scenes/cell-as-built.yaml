# The twin cell AS BUILT: scenes/cell.yaml with an arm whose kinematics differ from the
# datasheet's (robot.as_built), the camera and the scanner mounted off their nominal poses, a lens
# of its own and the scanner's clock 3.7 ms ahead of the robot's, as a real cell differs from its
# drawings. `binpick calibrate ... --twin-truth scenes/cell-as-built.yaml`
# makes the twin from this file and calibrates with scenes/cell.yaml's nominal values as the start;
# its errors are measured against the values here. Nothing else differs from scenes/cell.yaml.
#
# binpick cell configuration: the default, for the MuJoCo twin of the cell (REFERENCE.md).
#
# Lengths in mm and angles in degrees, as the keys say. Poses are KUKA X Y Z A B C:
#   {xyz_mm: [x, y, z], abc_deg: [a, b, c]} with R = Rz(A) * Ry(B) * Rx(C).
# Frames: X_AB is the pose of frame B in frame A; "Base" is the robot base.
# Check a changed copy with:  binpick config check FILE

cell:
  name: binpick-twin-as-built

robot:
  backend: twin                  # twin | kuka
  home_deg: [0, -90, 90, 0, 90, 0]
  # TCP pose from which the flange camera images the whole boat.
  camera_home: {xyz_mm: [750, 70, 440], abc_deg: [180, 0, 180]}
  pose_history_s: 30             # how long published poses are kept for scan tagging
  # The arm as built (the twin's truth: a controller's configuration has none): its real base off
  # the drawn one, each joint's origin off the datasheet's by a few tenths of a mm and its zero off
  # by a few hundredths of a degree, as on an uncalibrated KR 5 arc (about 1 mm of absolute error
  # at the TCP). The controller's kinematics, and every pose it reports, are the nominal ones.
  as_built:
    base: {xyz_mm: [0.6, -0.4, 0.3], abc_deg: [0.03, -0.02, 0.015]}
    joint_offsets_deg: [0.03, -0.04, 0.05, -0.03, 0.04, -0.05]
    joint_origin_errors_mm:
      A1: [0.2, -0.1, 0.3]
      A2: [-0.3, 0.2, 0.1]
      A3: [0.4, -0.2, -0.1]
      A4: [-0.2, 0.3, 0.2]
      A5: [0.1, -0.2, 0.1]
      A6: [0.2, 0.1, -0.2]
  speeds:
    ptp_percent: 50              # of each axis's maximum speed ($VEL_AXIS)
    acceleration_percent: 50     # $ACC_AXIS
    lin_mm_s: 250                # $VEL.CP for LIN moves
    scan_mm_s: 100               # during the laser sweep (0.5 mm between profiles at 200 Hz)
    approach_mm: 50              # pick approach distance above the grasp
  kuka:                          # the PC side of the RSI Ethernet link (PROTOCOL.md)
    listen_address: 0.0.0.0
    port: 49152
    controller_address: 127.0.0.1  # the only peer accepted; the KRC's address at a site
    cycle_ms: 12
    max_late_packets: 10
    command_timeout_s: 60

camera:
  backend: twin                  # twin | basler
  exposure_us: 10000
  gain_db: 0
  trigger: software              # software | line
  intrinsics:                    # Basler ace class, 1280 x 1024 mono
    width_px: 1280
    height_px: 1024
    fx_px: 1812.4
    fy_px: 1811.1
    cx_px: 646.5
    cy_px: 507.2
    distortion: [-0.062, 0.041, 0.0004, -0.0003, 0]  # OpenCV k1 k2 p1 p2 k3
  basler:
    address: ""                  # camera IPv4 address; empty: open by serial
    serial: ""
    packet_size_bytes: 1500      # GevSCPSPacketSize; 9000 with jumbo frames
    inter_packet_delay_ticks: 0  # GevSCPD
    timeout_ms: 2000
    line_trigger_source: Line1   # with trigger: line
    buffers: 4                   # stream buffers in the pool
    frame_retries: 2             # frames with missing packets retried before a grab fails

scanner:
  backend: twin                  # twin | scancontrol
  model: scanCONTROL2900-50
  profile_rate_hz: 200
  points_per_profile: 1280       # 160, 320, 640 or 1280
  exposure_us: 1000
  scancontrol:
    address: ""                  # sensor IPv4 address; empty: the first one found
    serial: ""

calibration:
  # The flange frame is the ROS-Industrial one (z out of the flange); turning the TCP by A = 90
  # about the rod makes the TCP read A 180 B 0 C 180 at home, KUKA's usual tool-down pose.
  X_FlangeTcp: {xyz_mm: [0, 0, 180], abc_deg: [90, 0, 0]}       # suction cup tip, z out of the cup
  X_FlangeCamera: {xyz_mm: [71.2, -0.8, 41.5], abc_deg: [90.4, -0.3, 0.25]}   # optical frame, z along the view
  # The scanner's front is 60 mm above the cup's tip: sweeping with the boat floor 117 mm away (near
  # the far end of a 2900-50's range) the cup clears the 50 mm walls, and the housing clears them in a pick.
  X_FlangeScanner: {xyz_mm: [-69.2, -1.1, 120.6], abc_deg: [0.3, 0.2, -0.35]}  # x along the laser line, z measuring
  scanner_time_offset_ms: 3.7     # profile clock minus pose clock

boat:
  X_BaseBoat: {xyz_mm: [750, 0, 100], abc_deg: [0, 0, 0]}  # centre of the interior floor, x along it
  interior_length_mm: 270
  interior_width_mm: 150
  wall_height_mm: 50
  wall_thickness_mm: 3

pellet:
  diameter_mm: 12
  length_mm: 14
  density_g_cm3: 6

tube:
  X_BaseTube: {xyz_mm: [500, 400, 150], abc_deg: [0, 0, 0]}  # nominal mouth centre, z up the tube
  inner_diameter_mm: 13
  length_mm: 150
  mouth_uncertainty_mm: 10

gripper:
  cup_diameter_mm: 8
  rod_diameter_mm: 10

safety:                          # the TCP must stay inside this box (robot base frame)
  workspace_min_mm: [250, -700, 60]
  workspace_max_mm: [1300, 700, 1400]

perception:
  fusion: false                  # refine the scan's pellets with the camera image (README: fusion)
