<!-- RGB-D capture from a Kinect-class OpenNI2 device (or an .oni recording) as openni2_launch
     lays it out: topics under /camera (rgb/image_raw, depth_registered/image_raw and their
     camera_info), static tf camera_link -> camera_{rgb,depth}_optical_frame.
     Example: roslaunch marvis_bringup capture.launch device_id:=#1 rviz:=true -->
<launch>
  <arg name="device_id" default="#1" doc="'#N' = N-th device, a serial number, a URI or an .oni file"/>
  <arg name="rgb_camera_info_url" default="" doc="colour calibration (file:///... or package://...); empty: from the device's field of view"/>
  <arg name="depth_camera_info_url" default="" doc="depth (IR) calibration, used for unregistered depth"/>
  <arg name="depth_registration" default="true" doc="register depth to colour in the device"/>
  <arg name="publish_tf" default="true" doc="publish the static camera frames"/>
  <arg name="rviz" default="false" doc="also start rviz with rviz/marvis.rviz"/>
  <arg name="manager" default="" doc="load into this nodelet manager (e.g. /marvis_manager); empty: start camera_nodelet_manager"/>
  <arg name="manager_name" value="camera_nodelet_manager" if="$(eval manager == '')"/>
  <arg name="manager_name" value="$(arg manager)" unless="$(eval manager == '')"/>

  <group ns="camera">
    <node if="$(eval manager == '')" pkg="nodelet" type="nodelet" name="camera_nodelet_manager" args="manager"
          output="screen"/>
    <node pkg="nodelet" type="nodelet" name="depth_capture"
          args="load marvis_tracking/DepthCapture $(arg manager_name)" output="screen">
      <param name="device_id" value="$(arg device_id)"/>
      <param name="rgb_camera_info_url" value="$(arg rgb_camera_info_url)"/>
      <param name="depth_camera_info_url" value="$(arg depth_camera_info_url)"/>
      <param name="depth_registration" value="$(arg depth_registration)"/>
      <param name="publish_tf" value="$(arg publish_tf)"/>
    </node>
  </group>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz"
        args="-d $(find marvis_bringup)/rviz/marvis.rviz"/>
</launch>
