<!-- Replays a generated recording through launch/replay.launch and checks what a subscriber
     receives: rates, encodings, camera_info, ground-truth tf and that the face is found. -->
<launch>
  <arg name="root" doc="the project's top folder"/>
  <arg name="bag" doc="the recording"/>
  <arg name="frames" doc="frames it holds"/>
  <arg name="name" doc="names the test's result file"/>
  <include file="$(arg root)/launch/replay.launch">
    <arg name="bag" value="$(arg bag)"/>
    <arg name="start_delay" value="3.0"/>
  </include>
  <test test-name="recording_replay_$(arg name)" pkg="marvis_sim" type="check_recording.py" time-limit="90.0"
        args="$(arg name)">
    <param name="bag" value="$(arg bag)"/>
    <param name="frames" value="$(arg frames)"/>
  </test>
</launch>
