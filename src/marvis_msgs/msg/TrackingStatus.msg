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
# Per-stage wall time of this frame, milliseconds.
float32 face_segmentation_ms
float32 preprocessing_ms
float32 icp_ms
float32 integration_ms
float32 raycast_ms
float32 recovery_ms
float32 total_ms
