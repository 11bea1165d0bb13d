<!-- MARVIS's demo, started from another workspace through the installed marvis_bringup. -->
<launch>
  <arg name="bag"/>
  <arg name="out"/>
  <arg name="volume"/>
  <include file="$(find marvis_bringup)/launch/demo.launch">
    <arg name="bag" value="$(arg bag)"/>
    <arg name="out" value="$(arg out)"/>
    <arg name="volume" value="$(arg volume)"/>
  </include>
</launch>
