<!-- Replays a MARVIS recording (or any bag with the depth_capture topics) on simulated time.
     roslaunch marvis_bringup replay.launch bag:=bags/headsq_live.bag [rate:=1.0] [loop:=false] [rviz:=true] -->
<launch>
  <arg name="bag" doc="path of the bag to play"/>
  <arg name="rate" default="1.0"/>
  <arg name="loop" default="false"/>
  <arg name="start_delay" default="1.0" doc="seconds to wait before playing, so that subscribers connect"/>
  <arg name="rviz" default="false"/>
  <arg name="required" default="false" doc="shut the whole launch down when the bag ends"/>

  <param name="/use_sim_time" value="true"/>
  <arg name="loop_flag" value="--loop" if="$(arg loop)"/>
  <arg name="loop_flag" value="" unless="$(arg loop)"/>
  <node pkg="rosbag" type="play" name="replay" required="$(arg required)" output="screen"
        args="--clock --quiet --rate=$(arg rate) --delay=$(arg start_delay) $(arg loop_flag) $(arg bag)"/>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(find marvis_bringup)/rviz/marvis.rviz"/>
</launch>
