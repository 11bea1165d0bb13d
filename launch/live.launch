<!-- Live AR for a lab: an OpenNI2 RGB-D camera, a webcam looking at a mirror ball, and the whole
     chain (segmentation, tracking, registration, lighting, rendering) in one nodelet manager
     (zero-copy), with rviz. Start with the patient facing the camera: the reconstruction begins
     there and ends by itself once the head has turned far enough; the volume is then registered
     to it and follows the head. The model and its registration are saved to model_out, and
     `model:=` starts from a saved one, skipping the reconstruction.
     roslaunch marvis_bringup live.launch volume:=/data/patient_ct/ model_out:=$HOME/marvis/patient1
     roslaunch marvis_bringup live.launch volume:=/data/patient_ct/ model:=$HOME/marvis/patient1
     Arguments: camera (namespace), device_id, probe_device (webcam index, /dev/videoN or a video
     file), probe_pose (x y z yaw pitch roll of the probe camera in camera_link), volume,
     value_offset, anterior / superior (the volume's anatomy axes), estimate_scale (a generic
     volume), mode, preset, rviz. -->
<launch>
  <arg name="camera" default="camera"/>
  <arg name="device_id" default="#1" doc="OpenNI2 device: '#N', a serial number, a URI or an .oni file"/>
  <arg name="rgb_camera_info_url" default=""/>
  <arg name="depth_pattern" default="" doc="the Kinect's fixed depth error per pixel: calibrate_depth_pattern's file from a recording of a flat wall (README); empty: none"/>
  <arg name="probe_device" default="0" doc="the probe webcam: V4L2 index, /dev/videoN or a video file"/>
  <arg name="probe_camera_info_url" default=""/>
  <arg name="probe_pose" default="0 0.25 0 0 0 0" doc="x y z yaw pitch roll of probe_camera_link in camera_link (m, rad)"/>
  <arg name="probe_exposure" default="-1" doc="the probe webcam's manual exposure (CAP_PROP_EXPOSURE, V4L2: 100 us); -1: automatic"/>
  <arg name="probe_bracket" default="1" doc="> 1: cycle this many exposures from probe_exposure down (needs probe_exposure > 0) for an HDR probe"/>
  <arg name="probe_bracket_stops" default="4.5"/>
  <arg name="volume" doc="the patient's CT or MRI: DICOM series folder, NIfTI, NRRD or MetaImage"/>
  <arg name="series_uid" default="" doc="the DICOM series to read when volume is a folder (Series Instance UID); empty: the one with most slices"/>
  <arg name="value_offset" default="0"/>
  <arg name="anterior" default="-y"/>
  <arg name="superior" default="+z"/>
  <arg name="estimate_scale" default="false"/>
  <arg name="model" default="" doc="saved reference model (prefix) to start from"/>
  <arg name="model_out" default="$(env HOME)/.ros/marvis/model" doc="where a reconstructed model and its registration are saved"/>
  <arg name="mode" default="lit"/>
  <arg name="preset" default=""/>
  <arg name="technique" default="blend" doc="focus + context: blend cam smooth_contours visible_background_ct visible_background_mri"/>
  <arg name="background_file" default="$(env HOME)/.ros/marvis/background.png" doc="the empty room (rosservice call /marvis/background/capture), kept across restarts"/>
  <arg name="rviz" default="true"/>
  <arg name="manager" default="marvis_manager" doc="the nodelet manager (give each machine its own name when the chain is split)"/>
  <arg name="tracking_side" default="true" doc="the camera, the probe, segmentation, tracking, registration and lighting on this machine"/>
  <arg name="display_side" default="true" doc="rendering and compositing on this machine (README: two machines)"/>

  <node pkg="nodelet" type="nodelet" name="$(arg manager)" args="manager" output="screen">
    <param name="num_worker_threads" value="6"/>  <!-- default: one per core; stages must not queue behind each other -->
    <!-- Idle OpenMP threads sleep at once instead of spinning: the stages share two cores. -->
    <env name="OMP_WAIT_POLICY" value="PASSIVE"/>
  </node>
  <include if="$(arg tracking_side)" file="$(find marvis_bringup)/launch/capture.launch">
    <arg name="manager" value="/$(arg manager)"/>
    <arg name="device_id" value="$(arg device_id)"/>
    <arg name="rgb_camera_info_url" value="$(arg rgb_camera_info_url)"/>
  </include>
  <node if="$(arg tracking_side)" pkg="nodelet" type="nodelet" name="probe_camera" args="load marvis_lighting/ProbeCamera $(arg manager)" output="screen">
    <param name="device" value="$(arg probe_device)"/>
    <param name="camera_info_url" value="$(arg probe_camera_info_url)"/>
    <param name="frame_id" value="probe_camera_optical_frame"/>
    <param name="parent_frame" value="camera_link"/>
    <param name="pose" value="$(arg probe_pose)"/>
    <param name="exposure" value="$(arg probe_exposure)"/>
    <param name="bracket_size" value="$(arg probe_bracket)"/>
    <param name="bracket_stops" value="$(arg probe_bracket_stops)"/>
  </node>
  <include file="$(find marvis_bringup)/launch/ar.launch">
    <arg name="manager" value="$(arg manager)"/>
    <arg name="camera" value="$(arg camera)"/>
    <arg name="depth_pattern" value="$(arg depth_pattern)"/>
    <arg name="volume" value="$(arg volume)"/>
    <arg name="series_uid" value="$(arg series_uid)"/>
    <arg name="value_offset" value="$(arg value_offset)"/>
    <arg name="anterior" value="$(arg anterior)"/>
    <arg name="superior" value="$(arg superior)"/>
    <arg name="estimate_scale" value="$(arg estimate_scale)"/>
    <arg name="model" value="$(arg model)"/>
    <arg name="model_out" value="$(eval '' if arg('model') else arg('model_out'))"/>
    <arg name="registration_file" value="$(eval (arg('model') or arg('model_out')) + '.registration')"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="preset" value="$(arg preset)"/>
    <arg name="technique" value="$(arg technique)"/>
    <arg name="probe_bracket" value="$(arg probe_bracket)"/>
    <arg name="background_file" value="$(arg background_file)"/>
    <arg name="tracking_side" value="$(arg tracking_side)"/>
    <arg name="display_side" value="$(arg display_side)"/>
  </include>
  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(find marvis_bringup)/rviz/marvis.rviz"/>
</launch>
