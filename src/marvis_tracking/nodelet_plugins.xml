<class_libraries>
<library path="lib/libmarvis_tracking_nodelets">
  <class name="marvis_tracking/DepthCapture" type="marvis_tracking::DepthCaptureNodelet"
         base_class_type="nodelet::Nodelet">
    <description>
      RGB-D capture from an OpenNI2 device or .oni recording: publishes rgb/image_raw (rgb8),
      depth_registered/image_raw (16UC1, mm) and their camera_info, as openni2_launch does.
    </description>
  </class>
  <class name="marvis_tracking/Rectify" type="marvis_tracking::RectifyNodelet"
         base_class_type="nodelet::Nodelet">
    <description>
      Lens distortion removed, as image_proc's rectify does: image (+ its camera_info) ->
      image_rect in the pinhole camera of P; depth takes the nearest raw pixel, colour is
      interpolated.
    </description>
  </class>
  <class name="marvis_tracking/FaceSegmentation" type="marvis_tracking::FaceSegmentationNodelet"
         base_class_type="nodelet::Nodelet">
    <description>
      Viola-Jones face detection on rgb/image_rect_color, the face mapped to depth_registered/image_rect,
      the depth restricted to the head while reconstructing, Z cut and bilateral filter:
      publishes marvis/segmentation/depth (32FC1), its camera_info, face_roi and cloud.
    </description>
  </class>
</library>
<!-- The tracker in a library of its own, linked with only what it uses: respawned in a process
     of its own (tracker_standalone), it then starts without cv_bridge's imgcodecs (GDAL and
     a hundred libraries more, 0.1-0.3 s of its 1 s to track again). -->
<library path="lib/libmarvis_kinfu_tracker_nodelet">
  <class name="marvis_tracking/KinfuTracker" type="marvis_tracking::KinfuTrackerNodelet"
         base_class_type="nodelet::Nodelet">
    <description>
      KinectFusion reference model of the head and projective ICP tracking with head-pose
      recovery and relocalization: tf camera_depth_optical_frame -> patient_head,
      marvis/tracking/status, marvis/reference/depth and clouds; services reset,
      finish_reconstruction, save_model, load_model.
    </description>
  </class>
</library>
</class_libraries>
