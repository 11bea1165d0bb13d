#!/bin/bash
# Renders every mode and option of the ray caster with the offline tool into OUT/ (PNG):
# the CT head (headsq) and the MRI head (chris_t1), frontal and turned.
# Usage: render_gallery.sh TOOL DATA OUT
set -euo pipefail
tool=$1 data=$2 out=$3
mkdir -p "$out"
ct=(--volume "$data/volumes/headsq_64x64x93_u16le.mhd" --value-offset -1000 --superior -z --distance 0.5 --background 40,40,60)
mr=(--volume "$data/volumes/chris_t1.nii.gz" --distance 0.45 --background 40,40,60)
run() { "$tool" "$@" | sed 's/^/  /'; }
for mode in dvr mip iso preint lit preint_lit cpvr; do
  run "${mr[@]}" --mode $mode --out "$out/mr_$mode.png"
  run "${ct[@]}" --mode $mode --out "$out/ct_$mode.png"
done
run "${ct[@]}" --mode lit --preset ct_bone --yaw 30 --out "$out/ct_bone_lit_yaw30.png"
run "${ct[@]}" --mode lit --preset ct_soft_tissue --yaw 30 --out "$out/ct_soft_tissue_lit_yaw30.png"
run "${mr[@]}" --mode lit --preset mr_brain --yaw 40 --out "$out/mr_brain_lit_yaw40.png"
run "${mr[@]}" --mode lit --tricubic --out "$out/mr_lit_tricubic.png"
run "${mr[@]}" --mode lit --step 3 --out "$out/mr_lit_step3.png"
run "${mr[@]}" --mode lit --step 3 --jitter --out "$out/mr_lit_step3_jitter.png"
run "${mr[@]}" --mode lit --adaptive --out "$out/mr_lit_adaptive.png"
run "${mr[@]}" --mode lit --no-ess --no-ert --out "$out/mr_lit_no_ess_no_ert.png"
run "${mr[@]}" --mode lit --central-differences --out "$out/mr_lit_central_differences.png"
run "${mr[@]}" --mode preint_lit --yaw 60 --pitch -20 --clip-box 0 0 0.4 1 0.6 1 --out "$out/mr_clip_box_inferior_and_back_removed.png"
run "${mr[@]}" --mode preint_lit --yaw -35 --clip-plane 1 0 0 0 --out "$out/mr_clip_plane_right_half_removed.png"
run "${mr[@]}" --mode preint_lit --yaw -35 --clip-plane 1 0 0 0 --occlude --out "$out/mr_clip_plane_occluded.png"
run "${mr[@]}" --mode cpvr --kappa-t 3 --kappa-s 0.4 --preset mr_brain --out "$out/mr_cpvr_brain.png"
run "${mr[@]}" --mode iso --iso 60 --yaw -30 --pitch 20 --depth "$out/mr_iso_depth_0.1mm.png" --out "$out/mr_iso_turned.png"
