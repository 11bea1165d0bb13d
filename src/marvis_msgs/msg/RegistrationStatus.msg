# The medical volume's placement on the patient (latched on marvis/registration/status):
# patient_head_from_volume = [R diag(scale) | t], metres. tf carries the rigid part
# (head_frame -> volume_frame); a scale other than 1 (a generic volume) is applied by the
# renderer to the volume's own axes.
uint8 NONE=0        # no placement yet (no model, or the volume is still being prepared)
uint8 COARSE=1      # Algorithm 2 only: the fine registration did not converge
uint8 AUTOMATIC=2   # the automatic fine registration converged
uint8 USER=3        # set by the user (interactive marker or service)
uint8 SAVED=4       # loaded from the registration file for this model
std_msgs/Header header
uint8 source
string head_frame
string volume_frame
geometry_msgs/Transform transform   # the rigid part
geometry_msgs/Vector3 scale         # along the volume's x, y, z
bool converged
float32 rms_mm          # trimmed point-to-plane residual of the last automatic registration
float32 inlier_ratio    # share of the model within 3 mm of the volume's skin
float32 registration_ms
# Algorithm 2's placement that the last automatic registration started from (diagnostics).
geometry_msgs/Transform coarse_transform
geometry_msgs/Vector3 coarse_scale
string message
