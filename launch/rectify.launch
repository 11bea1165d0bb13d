<!-- Lens distortion removed from the RGB-D camera's images (marvis_tracking/Rectify, as
     image_proc's rectify): rgb/image_raw -> rgb/image_rect_color (interpolated) and
     depth_registered/image_raw -> depth_registered/image_rect (nearest pixel: no invented
     depths), each in the pinhole camera of its camera_info's P. Every later stage takes the
     rectified images; a camera without distortion passes its images on uncopied.
     Included by tracking.launch (both) and render.launch (colour, when run alone). -->
<launch>
  <arg name="manager" doc="nodelet manager to load into"/>
  <arg name="camera" default="camera" doc="namespace of the RGB-D topics"/>
  <arg name="color" default="true"/>
  <arg name="depth" default="true"/>
  <arg name="depth_pattern" default="" doc="the depth sensor's fixed error per pixel (calibrate_depth_pattern's file), taken off each raw depth image; empty: none"/>

  <node if="$(arg color)" pkg="nodelet" type="nodelet" name="rectify_color" output="screen"
        args="load marvis_tracking/Rectify $(arg manager)">
    <remap from="image" to="$(arg camera)/rgb/image_raw"/>
    <remap from="image_rect" to="$(arg camera)/rgb/image_rect_color"/>
  </node>
  <node if="$(arg depth)" pkg="nodelet" type="nodelet" name="rectify_depth" output="screen"
        args="load marvis_tracking/Rectify $(arg manager)">
    <remap from="image" to="$(arg camera)/depth_registered/image_raw"/>
    <remap from="image_rect" to="$(arg camera)/depth_registered/image_rect"/>
    <param name="depth_pattern" value="$(arg depth_pattern)"/>
  </node>
</launch>
