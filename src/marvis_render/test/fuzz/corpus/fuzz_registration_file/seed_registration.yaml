# MARVIS registration: the medical volume's physical frame (LPS, metres) in the reference
# model's frame, patient_head_from_volume = [rotation diag(scale) | translation].
rotation: [0.995004165, -0.0998334166, 0, 0.0998334166, 0.995004165, 0, 0, 0, 1]
scale: [0.001, 0.001, 0.001]
translation: [0.01, -0.02, 0.75]
source: automatic
rms_mm: 0.8
inlier_ratio: 0.93
model_points: 41235
model_centroid: [0.001, 0.002, 0.7]
volume: /data/head.nii.gz
