<!-- make bench-ar: the whole chain (ar.launch) in one nodelet manager, fed by marvis_sim/ArBench
     in the same manager: the recordings replayed at 30 Hz of wall time as a sensor delivers,
     scored against their ground truth (which only ArBench reads). Ends by itself.
     roslaunch marvis_bringup bench_ar.launch head:=headsq bags:="bags/headsq_scan.bag bags/headsq_live.bag" out:=build/bench/ar_headsq.json -->
<launch>
  <arg name="head" default="headsq"/>
  <arg name="bags" doc="recordings replayed in sequence (e.g. a scan, then live motion)"/>
  <arg name="phases" default="scan live"/>
  <arg name="out" doc="JSON written at the end"/>
  <arg name="work" doc="folder for the reconstructed model and its registration"/>
  <arg name="data" default="$(eval optenv('MARVIS_DATA', find('marvis_bringup') + '/../../../shared/data'))"/>
  <arg name="volume"/>
  <arg name="value_offset" default="0"/>
  <arg name="anterior" default="-y"/>
  <arg name="superior" default="+z"/>
  <arg name="mode" default="lit"/>
  <arg name="technique" default="blend" doc="the compositor's focus + context technique"/>
  <arg name="clip" default="" doc="the renderer's kept box (ar.launch); VB-MRI needs one"/>
  <arg name="clipped_cast_adaptive" default="true"/>
  <arg name="registration_study" default="true" doc="also the registration from perturbed starts"/>
  <arg name="manager" default="marvis_manager" doc="the nodelet manager's name (unique per host when the chain is split)"/>
  <arg name="tracking_side" default="true" doc="the sensor (ArBench), tracking, registration and lighting (false: on another host)"/>
  <arg name="display_side" default="true" doc="rendering and compositing (false: on another host)"/>
  <arg name="score_occlusion" default="false" doc="score occlusion against the recordings' true occluder masks"/>
  <arg name="depth_pattern" default="" doc="the sensor's fixed depth error per pixel (calibrate_depth_pattern's file); empty: none"/>

  <node pkg="nodelet" type="nodelet" name="$(arg manager)" args="manager" output="screen" required="true">
    <param name="num_worker_threads" value="6"/>  <!-- default: one per core; stages must not queue behind each other -->
    <!-- Idle OpenMP threads sleep at once instead of spinning: the stages share two cores. -->
    <env name="OMP_WAIT_POLICY" value="PASSIVE"/>
  </node>
  <include file="$(find marvis_bringup)/launch/ar.launch">
    <arg name="manager" value="$(arg manager)"/>
    <arg name="volume" value="$(arg volume)"/>
    <arg name="value_offset" value="$(arg value_offset)"/>
    <arg name="anterior" value="$(arg anterior)"/>
    <arg name="superior" value="$(arg superior)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="technique" value="$(arg technique)"/>
    <arg name="clip" value="$(arg clip)"/>
    <arg name="clipped_cast_adaptive" value="$(arg clipped_cast_adaptive)"/>
    <arg name="model_out" value="$(arg work)/model"/>
    <arg name="tracking_side" value="$(arg tracking_side)"/>
    <arg name="display_side" value="$(arg display_side)"/>
    <arg name="depth_pattern" value="$(arg depth_pattern)"/>
  </include>
  <node if="$(arg tracking_side)" pkg="nodelet" type="nodelet" name="ar_bench" args="load marvis_sim/ArBench $(arg manager)" output="screen">
    <param name="bags" value="$(arg bags)"/>
    <param name="phases" value="$(arg phases)"/>
    <param name="head" value="$(arg head)"/>
    <param name="data" value="$(arg data)"/>
    <param name="out" value="$(arg out)"/>
    <param name="value_offset" value="$(arg value_offset)"/>
    <param name="model_ply" value="$(arg work)/model.ply"/>
    <param name="registration_study" value="$(arg registration_study)"/>
    <param name="score_occlusion" value="$(arg score_occlusion)"/>
    <param name="occlusion_dump_dir" value="$(arg work)" if="$(arg score_occlusion)"/>
  </node>
</launch>
