<!-- Lighting from a light probe: runs light_probe_sh on probe_camera/image_raw (any webcam
     driver publishing there, or a replayed recording) and publishes marvis/lighting/sh; with
     source:=face, face_lighting estimates it from the patient's face instead (no probe).
     roslaunch marvis_bringup lighting.launch [w:=128] [smoothing:=0.5] [ball_radius:=150 ball_x:=320 ball_y:=240]
                                      [bracket:=true response_curve:=$HOME/.ros/probe_response.txt]
                                      [fx:=525 cx:=319.5 cy:=239.5]  (the probe camera's intrinsics)
     With no transform from the webcam's frame to target_frame on tf, publish one, e.g.
     rosrun tf2_ros static_transform_publisher X Y Z YAW PITCH ROLL camera_link probe_camera_optical_frame -->
<launch>
  <arg name="source" default="probe" doc="probe: a mirror ball's webcam (LightProbeSh); face: the patient's face, from the tracker's reference depth and the rectified colour image (FaceLighting)"/>
  <arg name="face_albedo" default="[0.45, 0.30, 0.24]" doc="source:=face: skin reflectance prior (linear RGB)"/>
  <arg name="face_exposure" default="1.0" doc="source:=face: the colour camera's exposure (1: SH in image units)"/>
  <arg name="camera" default="camera" doc="source:=face: the RGB-D camera's namespace (its rgb/image_rect_color, rgb/camera_info)"/>
  <arg name="w" default="128" doc="crop size of the ball"/>
  <arg name="gamma" default="2.2"/>
  <arg name="response_curve" default="" doc="file of 256 linear values (or R G B) for 8-bit 0..255 (instead of gamma); with bracket:=true and no such file yet, the response is recovered from the first brackets and saved there"/>
  <arg name="bracket" default="false" doc="take exposure brackets (probe_camera/bracket, probe_camera's bracket_size) instead of single images"/>
  <arg name="bracket_size" default="0" doc="frames a bracket must have (0: any)"/>
  <arg name="calibration_brackets" default="3" doc="brackets the response is recovered from"/>
  <arg name="smoothing" default="0.5" doc="0 = none; weight of the previous estimate"/>
  <arg name="ball_x" default="0"/>
  <arg name="ball_y" default="0"/>
  <arg name="ball_radius" default="0" doc="> 0: fixed ball, no detection"/>
  <arg name="mapping" default="mirror_ball" doc="mirror_ball or angular_map"/>
  <arg name="target_frame" default="camera_rgb_optical_frame" doc="frame of the published SH; empty = the probe's"/>
  <arg name="max_rate" default="0" doc="estimate at most this often (Hz); 0: every probe image"/>
  <arg name="manager" default="" doc="load into this nodelet manager; empty = standalone"/>
  <arg name="fx" default="0" doc="the probe camera's focal length (px): > 0 maps the ball in perspective (more exact near the rim); 0 = orthographic"/>
  <arg name="fy" default="$(arg fx)"/>
  <arg name="cx" default="0" doc="principal point (px), with fx"/>
  <arg name="cy" default="0"/>

  <arg name="mode" value="standalone marvis_lighting/LightProbeSh" if="$(eval manager == '')"/>
  <arg name="mode" value="load marvis_lighting/LightProbeSh $(arg manager)" unless="$(eval manager == '')"/>
  <node if="$(eval source == 'probe')" pkg="nodelet" type="nodelet" name="light_probe_sh" args="$(arg mode)" output="screen">
    <param name="w" value="$(arg w)"/>
    <param name="gamma" value="$(arg gamma)"/>
    <param name="response_curve" value="$(arg response_curve)"/>
    <param name="bracket" value="$(arg bracket)"/>
    <param name="bracket_size" value="$(arg bracket_size)"/>
    <param name="calibration_brackets" value="$(arg calibration_brackets)"/>
    <param name="smoothing" value="$(arg smoothing)"/>
    <param name="ball_x" value="$(arg ball_x)"/>
    <param name="ball_y" value="$(arg ball_y)"/>
    <param name="ball_radius" value="$(arg ball_radius)"/>
    <param name="mapping" value="$(arg mapping)"/>
    <param name="target_frame" value="$(arg target_frame)"/>
    <param name="max_rate" value="$(arg max_rate)"/>
    <param name="fx" value="$(arg fx)"/>
    <param name="fy" value="$(arg fy)"/>
    <param name="cx" value="$(arg cx)"/>
    <param name="cy" value="$(arg cy)"/>
  </node>

  <arg name="face_mode" value="standalone marvis_lighting/FaceLighting" if="$(eval manager == '')"/>
  <arg name="face_mode" value="load marvis_lighting/FaceLighting $(arg manager)" unless="$(eval manager == '')"/>
  <node if="$(eval source == 'face')" pkg="nodelet" type="nodelet" name="face_lighting" args="$(arg face_mode)" output="screen">
    <rosparam param="albedo" subst_value="true">$(arg face_albedo)</rosparam>
    <param name="exposure" value="$(arg face_exposure)"/>
    <param name="gamma" value="$(arg gamma)"/>
    <param name="max_rate" value="$(eval 5.0 if float(arg('max_rate')) == 0 else arg('max_rate'))"/>
    <remap from="camera/rgb/image_rect_color" to="$(arg camera)/rgb/image_rect_color"/>
    <remap from="camera/rgb/camera_info" to="$(arg camera)/rgb/camera_info"/>
  </node>
</launch>
