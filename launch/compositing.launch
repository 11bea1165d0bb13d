<!-- Focus + context compositing (marvis_render/Compositor): the renderer's volume image over the
     rectified colour image with one of the seed's techniques, and occluders in front of the
     patient (a hand, an instrument) shown as they are; publishes marvis/augmented/image_raw and
     marvis/augmented/occlusion_mask. marvis_render/BackgroundCapture captures the empty room
     for the visible-background techniques:
       rosservice call /marvis/background/capture     (before the patient sits down)
     A recording carries its background on marvis/background/image. Technique and parameters
     at run time: rosrun rqt_reconfigure rqt_reconfigure; CAM's focus: rviz "Publish Point". -->
<launch>
  <arg name="manager" doc="the nodelet manager of the chain"/>
  <arg name="camera" default="camera" doc="namespace of the RGB-D topics"/>
  <arg name="technique" default="blend" doc="blend cam smooth_contours visible_background_ct visible_background_mri"/>
  <arg name="background_file" default="" doc="the captured background is saved here and loaded at start (PNG); empty: not saved"/>
  <arg name="background_frames" default="30" doc="colour images averaged into the background"/>
  <arg name="snapshot_dir" default="" doc="write every 30th augmented frame here as PNG"/>
  <arg name="snapshot_techniques" default="false" doc="with snapshot_dir: also that frame with every technique side by side"/>
  <arg name="cycle_every" default="0" doc="demo: change the technique every n frames, named in the image (0: off)"/>

  <node pkg="nodelet" type="nodelet" name="compositor" args="load marvis_render/Compositor $(arg manager)" output="screen">
    <param name="technique" value="$(arg technique)"/>
    <param name="snapshot_dir" value="$(arg snapshot_dir)"/>
    <param name="snapshot_techniques" value="$(arg snapshot_techniques)"/>
    <param name="cycle_every" value="$(arg cycle_every)"/>
    <remap from="camera/rgb/image_rect_color" to="$(arg camera)/rgb/image_rect_color"/>
    <remap from="camera/rgb/camera_info" to="$(arg camera)/rgb/camera_info"/>
    <remap from="camera/depth_registered/image_rect" to="$(arg camera)/depth_registered/image_rect"/>
  </node>
  <node pkg="nodelet" type="nodelet" name="background_capture" args="load marvis_render/BackgroundCapture $(arg manager)" output="screen">
    <param name="file" value="$(arg background_file)"/>
    <param name="frames" value="$(arg background_frames)"/>
    <remap from="camera/rgb/image_rect_color" to="$(arg camera)/rgb/image_rect_color"/>
  </node>
</launch>
