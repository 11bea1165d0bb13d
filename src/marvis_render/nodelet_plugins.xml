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
