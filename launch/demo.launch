<!-- make demo: replays a recording of a session (a scan, then live motion) through the whole
     chain (ar.launch) and exports what it produces under `out`: the tracker reconstructs the
     head and finishes by itself, the registration places the CT on the model, the renderer
     draws it at the tracked pose. No node reads the recording's ground truth; only the
     exporter draws it beside the estimate, for comparison.
     roslaunch marvis_bringup demo.launch bag:=bags/demo/headsq_scan_live.bag out:=build/demo [rviz:=true] -->
<launch>
  <arg name="bag" doc="recording to replay"/>
  <arg name="out" doc="folder for the outputs"/>
  <arg name="volume" default="$(eval optenv('MARVIS_DATA', find('marvis_bringup') + '/../../../shared/data') + '/volumes/headsq_64x64x93_u16le.mhd')"/>
  <arg name="value_offset" default="-1000" doc="headsq stores HU + 1000"/>
  <arg name="superior" default="-z" doc="headsq: the crown toward low z"/>
  <arg name="rviz" default="false"/>
  <arg name="clip" default="" doc="the volume's kept box (ar.launch): the visible-background techniques show what is clipped away"/>
  <arg name="depth_pattern" default="" doc="the recording's sensor's fixed depth error (calibrate_depth_pattern's file); empty: none"/>

  <include file="$(find marvis_bringup)/launch/replay.launch">
    <arg name="bag" value="$(arg bag)"/>
    <arg name="required" value="true"/>
    <arg name="start_delay" value="3.0"/>
    <arg name="rviz" value="$(arg rviz)"/>
  </include>

  <node pkg="nodelet" type="nodelet" name="marvis_manager" args="manager" output="screen">
    <param name="num_worker_threads" value="6"/>  <!-- default: one per core; stages must not queue behind each other -->
    <!-- Idle OpenMP threads sleep at once instead of spinning: the stages share two cores. -->
    <env name="OMP_WAIT_POLICY" value="PASSIVE"/>
  </node>
  <include file="$(find marvis_bringup)/launch/ar.launch">
    <arg name="manager" value="marvis_manager"/>
    <arg name="volume" value="$(arg volume)"/>
    <arg name="value_offset" value="$(arg value_offset)"/>
    <arg name="superior" value="$(arg superior)"/>
    <arg name="model_out" value="$(arg out)/model"/>
    <arg name="snapshot_dir" value="$(arg out)"/>
    <arg name="snapshot_techniques" value="true"/>
    <arg name="clip" value="$(arg clip)"/>
    <arg name="depth_pattern" value="$(arg depth_pattern)"/>
    <arg name="cycle_techniques_every" value="60"/>  <!-- recording.avi shows each technique for 2 s in turn -->
  </include>

  <node pkg="marvis_sim" type="demo_exporter" name="demo_exporter" output="screen">
    <param name="out" value="$(arg out)"/>
  </node>
</launch>
