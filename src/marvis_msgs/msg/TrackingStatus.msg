# State of the KinectFusion reconstruction / ICP tracker, one message per depth frame.
uint8 RECONSTRUCTING=0
uint8 TRACKING=1
uint8 LOST=2
uint8 RECOVERED=3
std_msgs/Header header
uint8 state
# Point-to-plane ICP residual (RMS, metres) and number of inlier correspondences.
float32 icp_residual
uint32 inlier_count
uint32 icp_iterations
# Reconstruction's progress: frames fused into the model so far, and the yaw (deg) its views
# span (reconstruction finishes by itself at the tracker's auto_finish_yaw_span_deg).
uint32 frames_fused
float32 yaw_span_deg
# Per-stage wall time of this frame, milliseconds.
float32 preprocessing_ms
float32 icp_ms
float32 integration_ms
float32 raycast_ms
float32 recovery_ms
float32 total_ms
