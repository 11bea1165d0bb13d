<!-- make demo: replays a generated recording through every MARVIS node that exists and
     exports what they produce under `out`. Later stages (face segmentation, tracking,
     lighting, rendering) add their nodes here.
     roslaunch launch/demo.launch bag:=bags/headsq_live.bag out:=build/demo [rviz:=true] -->
<launch>
  <arg name="bag" doc="recording to replay"/>
  <arg name="out" doc="folder for the outputs"/>
  <arg name="rviz" default="false"/>

  <include file="$(dirname)/replay.launch">
    <arg name="bag" value="$(arg bag)"/>
    <arg name="required" value="true"/>
    <arg name="start_delay" value="2.0"/>
    <arg name="rviz" value="$(arg rviz)"/>
  </include>

  <!-- Lighting: SH coefficients of the room from the light probe, in the colour camera's frame. -->
  <node pkg="nodelet" type="nodelet" name="marvis_manager" args="manager" output="screen"/>
  <include file="$(dirname)/lighting.launch">
    <arg name="manager" value="marvis_manager"/>
  </include>

  <!-- Rendering: the volume at its ground-truth placement (medical_volume_gt) until the tracker lands. --><include file="$(dirname)/render.launch"><arg name="volume" value="$(dirname)/../../shared/data/volumes/headsq_64x64x93_u16le.mhd"/><arg name="value_offset" value="-1000"/><arg name="volume_frame" value="medical_volume_gt"/><arg name="publish_placement" value="false"/><arg name="manager" value="marvis_manager"/><arg name="snapshot_dir" value="$(arg out)"/></include>
  <node pkg="marvis_sim" type="demo_exporter" name="demo_exporter" output="screen">
    <param name="out" value="$(arg out)"/>
  </node>
</launch>
