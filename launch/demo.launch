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

  <node pkg="marvis_sim" type="demo_exporter" name="demo_exporter" output="screen">
    <param name="out" value="$(arg out)"/>
  </node>
</launch>
