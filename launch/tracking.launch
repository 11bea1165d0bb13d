<!-- Tracking: face segmentation and the KinectFusion tracker as nodelets in `manager`
     (one process, zero-copy images), fed by depth_capture's or a recording's topics.
     roslaunch marvis_bringup tracking.launch manager:=marvis_manager [camera:=camera] [model:=/path/prefix]
     Services: /kinfu_tracker/finish_reconstruction, reset, save_model, load_model. -->
<launch>
  <arg name="manager" default="marvis_manager"/>
  <arg name="start_manager" default="false" doc="start the nodelet manager here"/>
  <arg name="camera" default="camera" doc="namespace of the RGB-D topics"/>
  <arg name="z_max" default="1.3" doc="background cut, metres"/>
  <arg name="resolution" default="512" doc="TSDF voxels across 70 cm (256: faster)"/>
  <arg name="auto_finish_after_frames" default="0" doc="end reconstruction after n frames (0: by service or yaw span)"/>
  <arg name="auto_finish_yaw_span_deg" default="60" doc="end reconstruction once the views span this yaw (0: off)"/>
  <arg name="model" default="" doc="saved model (prefix of .tsdf/.ply) to start from, skipping reconstruction"/>
  <arg name="save_model_to" default="" doc="save a reconstructed model here (prefix) when reconstruction ends"/>
  <arg name="parent_frame" default="camera_depth_optical_frame"/>
  <arg name="detect_every_while_tracking" default="1" doc="face detection in every n-th frame while the tracker holds the head"/>
  <arg name="clipped_cast_adaptive" default="true" doc="marvis/reference/clipped_mask (VB-MRI): Algorithm 4's finer step only near the surface; false: everywhere"/>

  <arg name="tracker_standalone" default="false" doc="the tracker in a process of its own, respawned if it dies (it resumes from this session's saved model); images then reach it serialised"/>

  <arg name="rectify" default="true" doc="rectify colour and depth here (rectify.launch); false: another node publishes image_rect"/>
  <arg name="depth_pattern" default="" doc="the depth sensor's fixed error per pixel (calibrate_depth_pattern's file), removed before rectification; empty: none"/>

  <node if="$(arg start_manager)" pkg="nodelet" type="nodelet" name="$(arg manager)" args="manager" output="screen"/>

  <include if="$(arg rectify)" file="$(find marvis_bringup)/launch/rectify.launch">
    <arg name="manager" value="$(arg manager)"/>
    <arg name="camera" value="$(arg camera)"/>
    <arg name="depth_pattern" value="$(arg depth_pattern)"/>
  </include>

  <node pkg="nodelet" type="nodelet" name="face_segmentation" output="screen"
        args="load marvis_tracking/FaceSegmentation $(arg manager)">
    <remap from="rgb/image_rect_color" to="$(arg camera)/rgb/image_rect_color"/>
    <remap from="depth_registered/image_rect" to="$(arg camera)/depth_registered/image_rect"/>
    <remap from="depth_registered/camera_info" to="$(arg camera)/depth_registered/camera_info"/>
    <param name="z_max" value="$(arg z_max)"/>
    <param name="detect_every_while_tracking" value="$(arg detect_every_while_tracking)"/>
  </node>

  <node pkg="nodelet" type="nodelet" name="kinfu_tracker" output="screen" respawn="$(arg tracker_standalone)"
        args="$(eval 'standalone marvis_tracking/KinfuTracker' if arg('tracker_standalone') else 'load marvis_tracking/KinfuTracker ' + arg('manager'))">
    <env name="OMP_WAIT_POLICY" value="PASSIVE"/>
    <!-- the camera's whole depth: a fit is judged where the camera saw, not where segmentation cut -->
    <remap from="depth_registered/image_rect" to="$(arg camera)/depth_registered/image_rect"/>
    <param name="z_max" value="$(arg z_max)"/>
    <param name="resolution" value="$(arg resolution)"/>
    <param name="auto_finish_after_frames" value="$(arg auto_finish_after_frames)"/>
    <param name="auto_finish_yaw_span_deg" value="$(arg auto_finish_yaw_span_deg)"/>
    <param name="model_path" value="$(arg model)"/>
    <param name="save_model_to" value="$(arg save_model_to)"/>
    <param name="parent_frame" value="$(arg parent_frame)"/>
    <param name="clipped_cast_adaptive" value="$(arg clipped_cast_adaptive)"/>
  </node>
</launch>
