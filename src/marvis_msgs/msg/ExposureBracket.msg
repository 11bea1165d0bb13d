# One exposure bracket of the light-probe camera: the frames it took while cycling its
# exposure, and each frame's exposure, in one message so that no frame is paired with the
# wrong exposure. header.stamp is the last frame's; frames are in the order taken.
std_msgs/Header header
sensor_msgs/Image[] images
# Exposure of each image, in the camera's unit (seconds, or anything proportional to the
# exposure time): radiance estimated from the bracket is in "saturation at exposure 1".
float64[] exposures
