<library path="lib/libmarvis_lighting_nodelets">
  <class name="marvis_lighting/LightProbeSh" type="marvis_lighting::LightProbeShNodelet"
         base_class_type="nodelet::Nodelet">
    <description>
      Light-probe webcam image (probe_camera/image_raw) to spherical-harmonics lighting
      (marvis/lighting/sh) in the scene camera's frame, with a debug image.
    </description>
  </class>
</library>
