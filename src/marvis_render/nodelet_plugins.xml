<library path="lib/libmarvis_render_nodelets">
  <class name="marvis_render/VolumeRenderer" type="marvis_render::VolumeRendererNodelet"
         base_class_type="nodelet::Nodelet">
    <description>
      Ray casts the medical volume at the colour camera's intrinsics and at the pose of the
      volume's frame on tf, lit by marvis/lighting/sh; publishes marvis/render/volume_image
      (rgba8), marvis/render/volume_depth (32FC1) and marvis/augmented/image_raw (rgb8).
    </description>
  </class>
</library>
<library path="lib/libmarvis_registration_nodelet">
  <class name="marvis_render/Registration" type="marvis_render::RegistrationNodelet"
         base_class_type="nodelet::Nodelet">
    <description>
      Places the medical volume on the patient's reference model (marvis/reference/model):
      coarse (Algorithm 2) and fine (trimmed ICP) registration of the volume's skin, an
      interactive marker and services to fine-tune it, saved next to the model; publishes tf
      patient_head -> medical_volume and marvis/registration/status.
    </description>
  </class>
</library>
<library path="lib/libmarvis_compositor_nodelet">
  <class name="marvis_render/Compositor" type="marvis_render::CompositorNodelet"
         base_class_type="nodelet::Nodelet">
    <description>
      Composites the renderer's volume image over the colour image with a focus + context
      technique (blend, CAM, smooth contours, visible background on CT or MRI) and lets
      occluders in front of the reference model show the real image; publishes
      marvis/augmented/image_raw and marvis/augmented/occlusion_mask.
    </description>
  </class>
  <class name="marvis_render/BackgroundCapture" type="marvis_render::BackgroundCaptureNodelet"
         base_class_type="nodelet::Nodelet">
    <description>
      Captures the empty room on marvis/background/capture (std_srvs/Trigger): the mean of
      ~frames rectified colour images, saved to ~file and published latched on
      marvis/background/image (loaded from ~file at start).
    </description>
  </class>
</library>
