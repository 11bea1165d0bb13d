<!-- The augmented-reality chain, fed by a camera (live.launch) or a replay (demo.launch), in
     one nodelet manager (zero-copy images): face segmentation -> KinectFusion tracker
     (reconstructs, finishes by itself, tracks) -> registration of the volume to the model ->
     volume renderer at the registered placement, lit by the light probe's SH -> compositor
     (focus + context technique, occlusion) -> marvis/augmented/image_raw. No node reads
     ground truth.
     A saved model (model:=prefix) skips the reconstruction; a reconstructed one is saved to
     model_out (with its registration beside it, so that a restart loses nothing). -->
<launch>
  <arg name="manager" default="marvis_manager"/>
  <arg name="camera" default="camera" doc="namespace of the RGB-D topics"/>
  <arg name="volume" doc="the patient's CT or MRI: DICOM series folder, NIfTI, NRRD or MetaImage"/>
  <arg name="series_uid" default="" doc="the DICOM series to read when volume is a folder (Series Instance UID); empty: the one with most slices"/>
  <arg name="value_offset" default="0"/>
  <arg name="anterior" default="-y" doc="the volume's anterior axis (physical LPS)"/>
  <arg name="superior" default="+z" doc="the volume's superior axis"/>
  <arg name="estimate_scale" default="false" doc="true for a generic volume: scale per axis"/>
  <arg name="model" default="" doc="saved reference model (prefix of .tsdf/.ply) to start from"/>
  <arg name="model_out" default="" doc="where a reconstructed model is saved (prefix)"/>
  <arg name="registration_file" default="$(eval (arg('model') or arg('model_out')) + '.registration' if (arg('model') or arg('model_out')) else '')"/>
  <arg name="mode" default="lit" doc="rendering mode: dvr mip iso preint lit preint_lit cpvr"/>
  <arg name="preset" default="" doc="transfer function (empty: mr_skin for NIfTI, else ct_skin)"/>
  <arg name="render_threads" default="2"/>
  <arg name="clip" default="" doc="the volume's kept box, 'min_x min_y min_z max_x max_y max_z' (fractions of its index axes); empty: no clipping"/>
  <arg name="clipped_cast_adaptive" default="true" doc="VB-MRI's cast of the clipped model with Algorithm 4's finer step near the surface; false: that step everywhere"/>
  <arg name="snapshot_dir" default=""/>
  <arg name="snapshot_techniques" default="false" doc="with snapshot_dir: stills of every focus + context technique side by side"/>
  <arg name="cycle_techniques_every" default="0" doc="demo: the compositor changes technique every n frames, named in the image"/>
  <arg name="auto_finish_yaw_span_deg" default="60"/>
  <arg name="tracker_standalone" default="false" doc="the tracker in its own process, respawned if it dies, resuming from the model saved to model_out"/>
  <arg name="auto_finish_after_frames" default="0"/>
  <arg name="detect_every_while_tracking" default="5" doc="face detection in every n-th frame while the head is tracked (a relocalisation hint)"/>
  <arg name="technique" default="blend" doc="focus + context: blend cam smooth_contours visible_background_ct visible_background_mri"/>
  <arg name="background_file" default="" doc="the captured background (compositing.launch); empty: not saved"/>
  <arg name="lighting_rate" default="10" doc="SH estimates per second (the room's light changes slowly); 0: every probe image"/>
  <arg name="lighting_source" default="probe" doc="probe (a mirror ball's webcam) or face (the patient's face, no probe)"/>
  <arg name="probe_bracket" default="1" doc="> 1: the probe camera's exposure brackets of this many frames (probe_camera/bracket) instead of single images"/>
  <arg name="depth_pattern" default="" doc="the depth sensor's fixed error per pixel (calibrate_depth_pattern's file, from a recording of a flat wall); empty: none"/>
  <arg name="tracking_side" default="true" doc="run segmentation, tracking, registration and lighting here (false: another machine does)"/>
  <arg name="display_side" default="true" doc="run rendering and compositing here (false: another machine does)"/>
  <arg name="probe_response" default="$(env HOME)/.ros/marvis/probe_response.txt" doc="the probe camera's response curve; recovered from the first brackets and saved when missing"/>

  <include if="$(arg tracking_side)" file="$(find marvis_bringup)/launch/tracking.launch">
    <arg name="manager" value="$(arg manager)"/>
    <arg name="camera" value="$(arg camera)"/>
    <arg name="model" value="$(arg model)"/>
    <arg name="save_model_to" value="$(arg model_out)"/>
    <arg name="tracker_standalone" value="$(arg tracker_standalone)"/>
    <arg name="auto_finish_yaw_span_deg" value="$(arg auto_finish_yaw_span_deg)"/>
    <arg name="auto_finish_after_frames" value="$(arg auto_finish_after_frames)"/>
    <arg name="detect_every_while_tracking" value="$(arg detect_every_while_tracking)"/>
    <arg name="clipped_cast_adaptive" value="$(arg clipped_cast_adaptive)"/>
    <arg name="depth_pattern" value="$(arg depth_pattern)"/>
  </include>
  <include if="$(arg tracking_side)" file="$(find marvis_bringup)/launch/registration.launch">
    <arg name="manager" value="$(arg manager)"/>
    <arg name="volume" value="$(arg volume)"/>
    <arg name="series_uid" value="$(arg series_uid)"/>
    <arg name="value_offset" value="$(arg value_offset)"/>
    <arg name="preset" value="$(arg preset)"/>
    <arg name="anterior" value="$(arg anterior)"/>
    <arg name="superior" value="$(arg superior)"/>
    <arg name="estimate_scale" value="$(arg estimate_scale)"/>
    <arg name="registration_file" value="$(arg registration_file)"/>
  </include>
  <include if="$(arg tracking_side)" file="$(find marvis_bringup)/launch/lighting.launch">
    <arg name="manager" value="$(arg manager)"/>
    <arg name="max_rate" value="$(arg lighting_rate)"/>
    <arg name="source" value="$(arg lighting_source)"/>
    <arg name="camera" value="$(arg camera)"/>
    <arg name="bracket" value="$(eval int(arg('probe_bracket')) > 1)"/>
    <arg name="bracket_size" value="$(eval int(arg('probe_bracket')) if int(arg('probe_bracket')) > 1 else 0)"/>
    <arg name="response_curve" value="$(eval arg('probe_response') if int(arg('probe_bracket')) > 1 else '')"/>
  </include>
  <include if="$(arg display_side)" file="$(find marvis_bringup)/launch/render.launch">
    <arg name="manager" value="$(arg manager)"/>
    <arg name="camera" value="$(arg camera)"/>
    <arg name="volume" value="$(arg volume)"/>
    <arg name="series_uid" value="$(arg series_uid)"/>
    <arg name="value_offset" value="$(arg value_offset)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="preset" value="$(arg preset)"/>
    <arg name="publish_placement" value="false"/>
    <arg name="rectify" value="false"/>  <!-- tracking.launch rectifies colour and depth -->
    <arg name="threads" value="$(arg render_threads)"/>
    <arg name="clip" value="$(arg clip)"/>
    <arg name="publish_augmented" value="false"/>  <!-- the compositor does -->
  </include>
  <include if="$(arg display_side)" file="$(find marvis_bringup)/launch/compositing.launch">
    <arg name="manager" value="$(arg manager)"/>
    <arg name="camera" value="$(arg camera)"/>
    <arg name="technique" value="$(arg technique)"/>
    <arg name="background_file" value="$(arg background_file)"/>
    <arg name="snapshot_dir" value="$(arg snapshot_dir)"/>
    <arg name="snapshot_techniques" value="$(arg snapshot_techniques)"/>
    <arg name="cycle_every" value="$(arg cycle_techniques_every)"/>
  </include>
</launch>
