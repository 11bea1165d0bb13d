# Time one stage of the pipeline spent on one frame, published by each nodelet on
# marvis/timing: header.stamp is the frame's sensor stamp (the colour / depth image's).
std_msgs/Header header
string stage    # segmentation, tracking, clipped_model_cast, registration, rendering, blending, compositing
time started    # when the stage began work on this frame (wall clock, as the stamp)
float32 ms      # wall time of the stage's work on this frame
