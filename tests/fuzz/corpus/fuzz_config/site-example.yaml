# binpick cell configuration for a site: the real KUKA link, Basler camera and scanCONTROL.
#
# Copy it, set the addresses (and serials) of your devices, enter the calibration measured at
# commissioning, then check it in three steps:
#   binpick config check site.yaml              the file itself
#   binpick devices --config site.yaml          what answers on the network, and which entry it is
#   binpick clear --config site.yaml --dry-run  connect to every device without moving the robot

cell:
  name: site-example

robot:
  backend: kuka                  # twin | kuka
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
    listen_address: 0.0.0.0       # or this PC's address on the robot network
    port: 49152
    controller_address: 192.168.1.10  # the KRC's address: the only peer accepted
    cycle_ms: 12
    max_late_packets: 10
    command_timeout_s: 60

camera:
  backend: basler                # twin | basler
  exposure_us: 10000
  gain_db: 0
  trigger: software              # software | line
  intrinsics:                    # Basler ace class, 1280 x 1024 mono
    width_px: 1280
    height_px: 1024
    fx_px: 1800
    fy_px: 1800
    cx_px: 640
    cy_px: 512
    distortion: [0, 0, 0, 0, 0]  # OpenCV k1 k2 p1 p2 k3
  basler:
    address: 192.168.1.20        # camera IPv4 address; empty: open by serial
    serial: ""
    packet_size_bytes: 1500      # GevSCPSPacketSize; 9000 with jumbo frames
    inter_packet_delay_ticks: 0  # GevSCPD
    timeout_ms: 2000
    line_trigger_source: Line1   # with trigger: line
    buffers: 4                   # stream buffers in the pool
    frame_retries: 2             # frames with missing packets retried before a grab fails

scanner:
  backend: scancontrol           # twin | scancontrol (needs the vendor SDK in the build)
  model: scanCONTROL2900-50
  profile_rate_hz: 200
  points_per_profile: 1280       # 160, 320, 640 or 1280
  exposure_us: 1000
  scancontrol:
    address: 192.168.1.30        # sensor IPv4 address; empty: the first one found
    serial: ""

calibration:
  # The twin's nominal values: replace them with the site's calibration.
  # The flange frame is the ROS-Industrial one (z out of the flange); turning the TCP by A = 90
  # about the rod makes the TCP read A 180 B 0 C 180 at home, KUKA's usual tool-down pose.
  X_FlangeTcp: {xyz_mm: [0, 0, 180], abc_deg: [90, 0, 0]}       # suction cup tip, z out of the cup
  X_FlangeCamera: {xyz_mm: [70, 0, 40], abc_deg: [90, 0, 0]}   # optical frame, z along the view
  # The scanner's front is 60 mm above the cup's tip: sweeping with the boat floor 117 mm away (near
  # the far end of a 2900-50's range) the cup clears the 50 mm walls, and the housing clears them in a pick.
  X_FlangeScanner: {xyz_mm: [-70, 0, 120], abc_deg: [0, 0, 0]}  # x along the laser line, z measuring
  scanner_time_offset_ms: 0      # profile clock minus pose clock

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
