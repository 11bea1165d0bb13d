# Time one stage of the pipeline spent on one frame, published by each nodelet on
# marvis/timing: header.stamp is the frame's sensor stamp (the colour / depth image's).
std_msgs/Header header
string stage    # segmentation, tracking, registration, rendering, blending, lighting
float32 ms      # wall time of the stage's work on this frame
