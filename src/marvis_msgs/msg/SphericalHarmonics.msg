# Diffuse lighting estimated from a light probe: 9 real spherical-harmonics coefficients
# (bands 0..2) of the incident radiance, per colour channel, expressed in header.frame_id.
# Basis order (l,m): (0,0) (1,-1) (1,0) (1,1) (2,-2) (2,-1) (2,0) (2,1) (2,2); linear RGB.
std_msgs/Header header
float32[9] red
float32[9] green
float32[9] blue
# Dominant light (Eq. 5.9-5.10): unit direction towards the light, in header.frame_id,
# and its linear RGB colour.
geometry_msgs/Vector3 dominant_direction
std_msgs/ColorRGBA dominant_color
# True when no fresh probe image could be used and this repeats the last good estimate.
bool stale
