<library path="lib/libmarvis_lighting_nodelets">
  <class name="marvis_lighting/LightProbeSh" type="marvis_lighting::LightProbeShNodelet"
         base_class_type="nodelet::Nodelet">
    <description>
      Light-probe webcam image (probe_camera/image_raw) to spherical-harmonics lighting
      (marvis/lighting/sh) in the scene camera's frame, with a debug image.
    </description>
  </class>
  <class name="marvis_lighting/ProbeCamera" type="marvis_lighting::ProbeCameraNodelet"
         base_class_type="nodelet::Nodelet">
    <description>
      A webcam (OpenCV VideoCapture: V4L2 index or path, or a video file) for the light probe:
      probe_camera/image_raw (rgb8) and camera_info (camera_info_manager).
    </description>
  </class>
  <class name="marvis_lighting/FaceLighting" type="marvis_lighting::FaceLightingNodelet"
         base_class_type="nodelet::Nodelet">
    <description>
      Lighting from the patient's face when there is no probe: the tracker's reference depth
      and the rectified colour image to marvis/lighting/sh (9 x RGB SH, Lambertian fit).
    </description>
  </class>
</library>
