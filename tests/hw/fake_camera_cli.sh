#!/bin/sh
# The camera commands against Aravis's fake GigE Vision camera, run as its own process
# (arv-fake-gv-camera-0.8 from Debian's aravis-tools) on 127.0.0.1.
#   fake_camera_cli.sh BINPICK SITE_EXAMPLE_YAML WORK_DIR
set -u
binpick=$1 site=$2 work=$3
mkdir -p "$work"
# The site example with the camera on the fake, the robot's controller on loopback and its
# port free.
sed -e 's/address: 192.168.1.20 /address: 127.0.0.1    /' \
    -e 's/controller_address: 192.168.1.10/controller_address: 127.0.0.1/' \
    -e 's/port: 49152/port: 0/' "$site" > "$work/fake.yaml"
arv-fake-gv-camera-0.8 -i 127.0.0.1 -s BPCLI01 &
fake=$!
trap 'kill $fake 2>/dev/null; wait $fake 2>/dev/null' EXIT
sleep 1
fail=0
check() {  # check NAME EXPECTED_EXIT PATTERN COMMAND...
  name=$1 expected=$2 pattern=$3; shift 3
  out=$("$@" 2>&1); code=$?
  printf '%s\n' "--- $name (exit $code, expected $expected)" "$out"
  if [ "$code" -ne "$expected" ] || ! printf '%s\n' "$out" | grep -qF -e "$pattern"; then
    echo "FAILED: $name"; fail=1
  fi
}
check devices 4 "127.0.0.1       GigEVision camera (camera.basler.address)" \
  "$binpick" devices --config "$work/fake.yaml"
# The camera is there; the configured scanner is not: a finding, exit 4.
check devices_scanner_missing 4 "scanner  scancontrol scanCONTROL2900-50 at 192.168.1.30: NOT FOUND" \
  "$binpick" devices --config "$work/fake.yaml"
rm -f "$work/frame.png"
check grab 0 "Aravis Fake serial BPCLI01: frame" \
  "$binpick" camera grab --config "$work/fake.yaml" --out "$work/frame.png"
if [ ! -s "$work/frame.png" ]; then echo "FAILED: no $work/frame.png"; fail=1; fi
# The fake's 512 x 512 frames do not match the configured 1280 x 1024 intrinsics: the dry run
# finds the camera but reports the mismatch, and the robot and the scanner missing.
check dry_run 4 "camera   basler       MISSING  Aravis Fake serial BPCLI01, a 512 x 512 frame; camera.intrinsics are for 1280 x 1024" \
  "$binpick" clear --config "$work/fake.yaml" --dry-run --robot-wait-s 0.3
# Clearing with the cell's devices: refused while the transforms are the placeholders; with
# transforms of its own, the cell is composed and the first device that is not there is named
# (this build has no scanCONTROL SDK); a configuration mixing twin and cell devices is refused.
check clear_uncalibrated 3 "calibration: X_FlangeTcp X_FlangeCamera X_FlangeScanner still the identity" \
  "$binpick" clear --config "$work/fake.yaml" --report "$work/clear"
sed -e 's/X_FlangeTcp: {xyz_mm: \[0, 0, 180\]/X_FlangeTcp: {xyz_mm: [0.4, -0.2, 180.6]/' \
    -e 's/X_FlangeCamera: {xyz_mm: \[70, 0, 40\]/X_FlangeCamera: {xyz_mm: [70.8, 0.3, 39.5]/' \
    -e 's/X_FlangeScanner: {xyz_mm: \[-70, 0, 120\]/X_FlangeScanner: {xyz_mm: [-69.6, 0.1, 120.4]/' \
    "$work/fake.yaml" > "$work/calibrated.yaml"
check clear_cell_without_scanner 4 "binpick clear: the scanner is not ready: " \
  "$binpick" clear --config "$work/calibrated.yaml" --report "$work/clear"
sed -e 's/backend: scancontrol /backend: twin        /' "$work/calibrated.yaml" > "$work/mixed.yaml"
check clear_mixed 3 "mixes the cell's devices with the twin's (robot kuka, camera basler, scanner twin)" \
  "$binpick" clear --config "$work/mixed.yaml" --report "$work/clear"
exit $fail
