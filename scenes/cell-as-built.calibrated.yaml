# made by ci/calibrate-twin from scenes/cell.yaml (sha256 f122ed0b61df0662b1e862a8e79452e0206e008cc51e50e466ca1e59cf79e951) and scenes/cell-as-built.yaml (sha256 4b23ce45d13de2f3acc77d3035e50e3b1e18b2f057d133edd30a5b26304382d6)
# The calibrated configuration of the twin as built: what a site has after binpick calibrate.
# Do not edit; run ci/calibrate-twin again.
# binpick cell configuration: the default, for the MuJoCo twin of the cell (REFERENCE.md).
#
# Lengths in mm and angles in degrees, as the keys say. Poses are KUKA X Y Z A B C:
#   {xyz_mm: [x, y, z], abc_deg: [a, b, c]} with R = Rz(A) * Ry(B) * Rx(C).
# Frames: X_AB is the pose of frame B in frame A; "Base" is the robot base.
# Check a changed copy with:  binpick config check FILE

cell:
  name: binpick-twin

robot:
  backend: twin                  # twin | kuka
  home_deg: [0, -90, 90, 0, 90, 0]
  # TCP pose from which the flange camera images the whole boat.
  camera_home: {xyz_mm: [750, 70, 440], abc_deg: [180, 0, 180]}
  pose_history_s: 30             # how long published poses are kept for scan tagging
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
    fx_px: 1812.376
    fy_px: 1810.998
    cx_px: 646.364
    cy_px: 506.845
    distortion: [-0.064948, 0.061451, 0.000228, -0.000352, 0.000000] # OpenCV k1 k2 p1 p2 k3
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
  X_FlangeCamera: {xyz_mm: [71.5403, -1.7015, 42.3059], abc_deg: [90.80201, -0.18175, 0.24334]} # optical frame, z along the view
  # The scanner's front is 60 mm above the cup's tip: sweeping with the boat floor 117 mm away (near
  # the far end of a 2900-50's range) the cup clears the 50 mm walls, and the housing clears them in a pick.
  X_FlangeScanner: {xyz_mm: [-69.2681, -1.0730, 121.2190], abc_deg: [0.48497, 0.25445, -0.41803]} # x along the laser line, z measuring
  scanner_time_offset_ms: 3.703  # profile clock minus pose clock
  residuals:
    camera: {rms_px: 0.0684994881, views_used: 59, views_rejected: 0, fx_sd_px: 0.1857038219, cx_sd_px: 0.2396121894, cy_sd_px: 0.1858429487}
    hand_eye: {reprojection_rms_px: 1.601395755, reprojection_max_px: 3.935055495, position_sd_mm: 0.04310243612, angle_sd_deg: 0.01366840598, views: 30}
    scanner: {rms_mm: 0.1216228085, points: 3099179, profiles: 5368, position_sd_mm: 0.001621784126, angle_sd_deg: 0.001029517083}
    time_offset: {rms_mm: 0.005789555397, rms_at_zero_mm: 0.3209214473, edge_points: 239, forward: 118, backward: 121}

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
