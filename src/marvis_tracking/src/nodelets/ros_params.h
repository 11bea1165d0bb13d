// ROS parameters -> the tracking library's config structs, one function per struct (as
// voxblox_ros's ros_params.h does): each reads its ~names (docs/nodes.md lists them) with the
// struct's own defaults and records every problem in `params`, so that a nodelet reports
// them all at once (marvis_msgs/node_params.h).
#pragma once

#include <marvis_msgs/node_params.h>

#include "marvis_tracking/capture_config.hpp"
#include "marvis_tracking/face_segmentation.hpp"
#include "marvis_tracking/kinfu_tracker.hpp"
#include "marvis_tracking/tsdf_volume.hpp"

#include <string>

namespace marvis_tracking {

// The capture's device, streams, frames and calibration URLs; `camera` prefixes the default
// frame ids. CaptureConfig::validate's problems included.
inline CaptureConfig readCaptureConfig(marvis_msgs::NodeParams& params, const std::string& camera) {
  CaptureConfig c;
  params.read("device_id", c.device_id, c.device_id);
  params.read("rgb_width", c.colour.width, c.colour.width);
  params.read("rgb_height", c.colour.height, c.colour.height);
  params.read("rgb_fps", c.colour.fps, c.colour.fps);
  params.read("depth_width", c.depth.width, c.depth.width);
  params.read("depth_height", c.depth.height, c.depth.height);
  params.read("depth_fps", c.depth.fps, c.depth.fps);
  params.read("depth_registration", c.depth_registration, c.depth_registration);
  params.read("rgb_frame_id", c.colour_frame_id, camera + "_rgb_optical_frame");
  params.read("depth_frame_id", c.depth_frame_id, camera + "_depth_optical_frame");
  params.read("rgb_camera_info_url", c.colour_camera_info_url, c.colour_camera_info_url);
  params.read("depth_camera_info_url", c.depth_camera_info_url, c.depth_camera_info_url);
  params.read("retry_period", c.retry_period_s, c.retry_period_s);
  params.read("sync_tolerance", c.sync_tolerance_s, c.sync_tolerance_s);
  params.read("frame_timeout", c.frame_timeout_s, c.frame_timeout_s);
  params.add(c.validate());
  return c;
}

// The segmentation's detector, depth cut and bilateral filter.
inline FaceSegmentationParams readFaceSegmentationParams(marvis_msgs::NodeParams& params) {
  FaceSegmentationParams p;
  params.read("cascade_path", p.detector.cascade_path, p.detector.cascade_path);
  params.read("detection_downscale", p.detector.downscale, p.detector.downscale);
  params.read("z_max", p.z_max, p.z_max);
  params.read("bilateral_sigma_d", p.bilateral.sigma_d, p.bilateral.sigma_d);
  params.read("bilateral_sigma_c", p.bilateral.sigma_c, p.bilateral.sigma_c);
  params.read("bilateral_radius", p.bilateral.radius, p.bilateral.radius);
  params.read("blob_after_frames", p.blob_after_frames, p.blob_after_frames);
  params.positive("detection_downscale", p.detector.downscale);
  params.positive("z_max", p.z_max);
  params.positive("bilateral_sigma_d", p.bilateral.sigma_d);
  params.positive("bilateral_sigma_c", p.bilateral.sigma_c);
  params.atLeast("bilateral_radius", p.bilateral.radius, 0);
  params.atLeast("blob_after_frames", p.blob_after_frames, 0);
  return p;
}

// The tracker's TSDF, depth cut, ICP gates, automatic end of the reconstruction and recovery.
inline KinfuParams readKinfuParams(marvis_msgs::NodeParams& params) {
  KinfuParams p;
  params.read("resolution", p.tsdf.resolution, p.tsdf.resolution);
  params.read("truncation_voxels", p.tsdf.truncation_voxels, p.tsdf.truncation_voxels);
  params.read("z_max", p.z_max, p.z_max);
  params.read("auto_finish_yaw_span_deg", p.auto_finish_yaw_span_deg, p.auto_finish_yaw_span_deg);
  params.read("auto_finish_min_frames", p.auto_finish_min_frames, p.auto_finish_min_frames);
  params.read("auto_finish_after_frames", p.auto_finish_after_frames, p.auto_finish_after_frames);
  params.read("recovery", p.recovery, p.recovery);
  params.read("splat_frozen_model", p.splat_frozen_model, p.splat_frozen_model);
  params.read("icp_max_distance", p.icp.max_distance, p.icp.max_distance);
  params.read("icp_max_angle_deg", p.icp.max_angle_deg, p.icp.max_angle_deg);
  params.atLeast("resolution", p.tsdf.resolution, 8);
  params.positive("truncation_voxels", p.tsdf.truncation_voxels);
  params.check([&] { KinfuTracker::checkRuntimeParams(p); });  // the ICP gates, z_max, the automatic end
  return p;
}

// The clipped model's cast for VB-MRI (Algorithm 4's step).
inline ClippedCastParams readClippedCastParams(marvis_msgs::NodeParams& params) {
  ClippedCastParams p;
  params.read("clipped_cast_step_voxels", p.step_voxels, p.step_voxels);
  params.read("clipped_cast_adaptive", p.adaptive, p.adaptive);
  params.positive("clipped_cast_step_voxels", p.step_voxels);
  return p;
}

}  // namespace marvis_tracking
