<!-- Registration: places the medical volume on the tracked head (patient_head -> medical_volume
     on tf, marvis/registration/status), automatically when the tracker's reference model is
     frozen, fine-tuned with the interactive marker marvis/registration/marker in rviz or the
     services /registration/set_registration, get_registration and register.
     roslaunch marvis_bringup registration.launch volume:=/path/ct.nii.gz registration_file:=/path/model.registration -->
<launch>
  <arg name="volume" doc="DICOM series folder, NIfTI, NRRD or MetaImage"/>
  <arg name="series_uid" default="" doc="the DICOM series to read when volume is a folder (Series Instance UID); empty: the one with most slices"/>
  <arg name="value_offset" default="0" doc="added to every voxel (headsq stores HU + 1000: -1000)"/>
  <arg name="preset" default="" doc="transfer function whose iso-value is the skin; empty: mr_skin for NIfTI, else ct_skin"/>
  <arg name="iso_value" default="nan" doc="the skin's iso-value in the volume's units (nan: the preset's)"/>
  <arg name="anterior" default="-y" doc="the volume's anterior axis (physical LPS)"/>
  <arg name="superior" default="+z" doc="the volume's superior axis"/>
  <arg name="estimate_scale" default="false" doc="true for a generic volume (not the patient's own scan): scale per axis"/>
  <arg name="registration_file" default="" doc="where the placement is saved and loaded from (next to the model)"/>
  <arg name="manager" default="" doc="load into this nodelet manager; empty = standalone"/>

  <arg name="launch_mode" value="standalone marvis_render/Registration" if="$(eval manager == '')"/>
  <arg name="launch_mode" value="load marvis_render/Registration $(arg manager)" unless="$(eval manager == '')"/>
  <node pkg="nodelet" type="nodelet" name="registration" args="$(arg launch_mode)" output="screen">
    <param name="volume" value="$(arg volume)"/>
    <param name="series_uid" value="$(arg series_uid)"/>
    <param name="value_offset" value="$(arg value_offset)"/>
    <param name="preset" value="$(arg preset)"/>
    <param name="iso_value" value="$(arg iso_value)"/>
    <param name="anterior" value="$(arg anterior)"/>
    <param name="superior" value="$(arg superior)"/>
    <param name="estimate_scale" value="$(arg estimate_scale)"/>
    <param name="registration_file" value="$(arg registration_file)"/>
  </node>
</launch>
