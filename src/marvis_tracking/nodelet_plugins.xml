<library path="lib/libmarvis_tracking_nodelets">
  <class name="marvis_tracking/DepthCapture" type="marvis_tracking::DepthCaptureNodelet"
         base_class_type="nodelet::Nodelet">
    <description>
      RGB-D capture from an OpenNI2 device or .oni recording: publishes rgb/image_raw (rgb8),
      depth_registered/image_raw (16UC1, mm) and their camera_info, as openni2_launch does.
    </description>
  </class>
</library>
