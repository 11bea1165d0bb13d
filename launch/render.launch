<!-- Volume rendering: marvis_render/VolumeRenderer ray casts the medical volume at the colour
     camera's intrinsics and at the pose of `volume_frame` on tf, lit by marvis/lighting/sh,
     and publishes marvis/render/volume_image, marvis/render/volume_depth and
     marvis/augmented/image_raw (the render alpha-blended over the rectified colour image).
     roslaunch marvis_bringup render.launch volume:=/path/ct.nii.gz [mode:=lit] [preset:=ct_skin]
     Modes: dvr mip iso preint lit preint_lit cpvr; presets: ct_skin ct_bone ct_soft_tissue
     mr_skin mr_brain or a .tf file; run-time changes: rosrun rqt_reconfigure rqt_reconfigure -->
<launch>
  <arg name="volume" doc="DICOM series folder, NIfTI, NRRD or MetaImage"/>
  <arg name="series_uid" default="" doc="the DICOM series to read when volume is a folder (Series Instance UID); empty: the one with most slices"/>
  <arg name="value_offset" default="0" doc="added to every voxel (headsq stores HU + 1000: -1000)"/>
  <arg name="mode" default="lit"/>
  <arg name="preset" default="" doc="empty: mr_skin for NIfTI, else ct_skin"/>
  <arg name="step_mm" default="1.0"/>
  <arg name="volume_frame" default="medical_volume" doc="tf frame of the volume's physical (LPS, metres) frame"/>
  <arg name="publish_placement" default="true" doc="publish patient_head -> volume_frame (identity): for a graph without the registration"/>
  <arg name="snapshot_dir" default="" doc="write every 30th augmented frame here as PNG"/>
  <arg name="manager" default="" doc="load into this nodelet manager; empty = standalone"/>
  <arg name="camera" default="camera" doc="namespace of the colour topics"/>
  <arg name="threads" default="2" doc="render threads"/>
  <arg name="publish_augmented" default="true" doc="publish marvis/augmented/image_raw (the plain blend); false: compositing.launch does"/>
  <arg name="clip" default="" doc="keep only this box of the volume, 'min_x min_y min_z max_x max_y max_z' as fractions of each index axis (VB-MRI shows the background where the clipped part was); empty: the whole volume"/>
  <arg name="rectify" default="true" doc="rectify the colour image here (rectify.launch; needs a manager); false: tracking.launch does"/>

  <arg name="launch_mode" value="standalone marvis_render/VolumeRenderer" if="$(eval manager == '')"/>
  <arg name="launch_mode" value="load marvis_render/VolumeRenderer $(arg manager)" unless="$(eval manager == '')"/>
  <include if="$(eval rectify and manager != '')" file="$(find marvis_bringup)/launch/rectify.launch">
    <arg name="manager" value="$(arg manager)"/>
    <arg name="camera" value="$(arg camera)"/>
    <arg name="depth" value="false"/>
  </include>
  <node if="$(eval rectify and manager == '')" pkg="nodelet" type="nodelet" name="rectify_color" output="screen"
        args="standalone marvis_tracking/Rectify">
    <remap from="image" to="$(arg camera)/rgb/image_raw"/>
    <remap from="image_rect" to="$(arg camera)/rgb/image_rect_color"/>
  </node>
  <node pkg="nodelet" type="nodelet" name="volume_renderer" args="$(arg launch_mode)" output="screen">
    <param name="volume" value="$(arg volume)"/>
    <param name="series_uid" value="$(arg series_uid)"/>
    <param name="value_offset" value="$(arg value_offset)"/>
    <param name="mode" value="$(arg mode)"/>
    <param name="preset" value="$(arg preset)"/>
    <param name="step_mm" value="$(arg step_mm)"/>
    <param name="volume_frame" value="$(arg volume_frame)"/>
    <param name="publish_placement" value="$(arg publish_placement)"/>
    <param name="publish_augmented" value="$(arg publish_augmented)"/>
    <param name="snapshot_dir" value="$(arg snapshot_dir)"/>
    <param name="threads" value="$(arg threads)"/>
    <param name="clip_box" value="$(eval arg('clip') != '')"/>
    <param name="clip_min_x" value="$(eval float((arg('clip') or '0 0 0 1 1 1').split()[0]))"/>
    <param name="clip_min_y" value="$(eval float((arg('clip') or '0 0 0 1 1 1').split()[1]))"/>
    <param name="clip_min_z" value="$(eval float((arg('clip') or '0 0 0 1 1 1').split()[2]))"/>
    <param name="clip_max_x" value="$(eval float((arg('clip') or '0 0 0 1 1 1').split()[3]))"/>
    <param name="clip_max_y" value="$(eval float((arg('clip') or '0 0 0 1 1 1').split()[4]))"/>
    <param name="clip_max_z" value="$(eval float((arg('clip') or '0 0 0 1 1 1').split()[5]))"/>
    <remap from="camera/rgb/image_rect_color" to="$(arg camera)/rgb/image_rect_color"/>
    <remap from="camera/rgb/camera_info" to="$(arg camera)/rgb/camera_info"/>
  </node>
</launch>
