<library path="lib/libmarvis_sim_nodelets">
  <class name="marvis_sim/ArBench" type="marvis_sim::ArBenchNodelet" base_class_type="nodelet::Nodelet">
    <description>
      The live AR benchmark: replays recordings at 30 Hz of wall time into the chain's manager
      (camera topics and static frames only, restamped as a driver would) and scores the
      augmented images, latency, stages and the overlay against the recordings' ground truth.
    </description>
  </class>
</library>
