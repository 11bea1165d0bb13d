// VolumeRenderer: colour image + camera_info in; the volume rendered at the camera's
// intrinsics and at the pose of `volume_frame` from tf out (marvis/render/volume_image rgba8,
// marvis/render/volume_depth 32FC1), and that render alpha-blended over the colour image
// (marvis/augmented/image_raw). Lighting from marvis/lighting/sh (a headlight until one
// arrives). All rendering lives in the ROS-free library; this adapts topics, tf, parameters.
#include "marvis_render/render_setup.hpp"
#include "marvis_render/sh_light.hpp"
#include "marvis_render/volume_itk.hpp"

#include <cv_bridge/cv_bridge.h>
#include <dynamic_reconfigure/server.h>
#include <image_transport/image_transport.h>
#include <marvis_msgs/SphericalHarmonics.h>
#include <marvis_render/VolumeRendererConfig.h>
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>
#include <ros/package.h>
#include <ros/ros.h>
#include <sensor_msgs/image_encodings.h>
#include <tf2_eigen/tf2_eigen.h>
#include <tf2_ros/static_transform_broadcaster.h>
#include <tf2_ros/transform_listener.h>

#include <atomic>
#include <memory>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace marvis_render {

class VolumeRendererNodelet : public nodelet::Nodelet {
 private:
  void onInit() override {
    ros::NodeHandle& nh = getNodeHandle();
    ros::NodeHandle& pnh = getPrivateNodeHandle();
    std::string volume_path;
    double value_offset = 0;
    pnh.param("volume", volume_path, std::string());
    pnh.param("value_offset", value_offset, 0.0);
    pnh.param("presets_dir", presets_dir_, ros::package::getPath("marvis_render") + "/transfer_functions");
    pnh.param("volume_frame", volume_frame_, std::string("medical_volume"));
    pnh.param("head_frame", head_frame_, std::string("patient_head"));
    pnh.param("publish_placement", publish_placement_, true);
    pnh.param("tf_timeout", tf_timeout_, 0.05);
    pnh.param("snapshot_dir", snapshot_dir_, std::string());  // write every snapshot_every-th augmented frame
    pnh.param("snapshot_every", snapshot_every_, 30);
    try {
      if (volume_path.empty()) throw VolumeReadError("parameter ~volume is empty");
      Volume volume = loadVolumeItk(volume_path);
      if (value_offset != 0)
        for (float& v : volume.data) v += float(value_offset);
      mr_like_ = volume.description.find("Nifti") != std::string::npos;
      caster_ = std::make_unique<RayCaster>(volume);
      NODELET_INFO("volume_renderer: %s, %d x %d x %d voxels", volume.description.c_str(), volume.size.x(),
                   volume.size.y(), volume.size.z());
    } catch (const std::exception& e) {
      NODELET_FATAL("volume_renderer: cannot load the volume: %s; not rendering", e.what());
      return;
    }
    if (publish_placement_) {
      // Default placement until registration refines it: the volume's frame is the head's.
      geometry_msgs::TransformStamped t;
      t.header.stamp = ros::Time::now();
      t.header.frame_id = head_frame_;
      t.child_frame_id = volume_frame_;
      t.transform.rotation.w = 1;
      static_broadcaster_ = std::make_unique<tf2_ros::StaticTransformBroadcaster>();
      static_broadcaster_->sendTransform(t);
    }
    tf_listener_ = std::make_unique<tf2_ros::TransformListener>(tf_buffer_);
    it_ = std::make_unique<image_transport::ImageTransport>(nh);
    image_pub_ = it_->advertise("marvis/render/volume_image", 1);
    depth_pub_ = it_->advertise("marvis/render/volume_depth", 1);
    augmented_pub_ = it_->advertise("marvis/augmented/image_raw", 1);
    sh_sub_ = nh.subscribe("marvis/lighting/sh", 2, &VolumeRendererNodelet::onSh, this);
    reconfigure_ = std::make_unique<dynamic_reconfigure::Server<VolumeRendererConfig>>(config_mutex_, pnh);
    reconfigure_->setCallback([this](VolumeRendererConfig& c, uint32_t) { onReconfigure(c); });
    camera_sub_ = it_->subscribeCamera("camera/rgb/image_raw", 2, &VolumeRendererNodelet::onImage, this);
  }

  void onReconfigure(VolumeRendererConfig& c) {
    std::lock_guard<std::mutex> lock(render_mutex_);
    RenderOptions o;
    try {
      applyModeName(c.mode, o);
      const std::string preset = c.preset.empty() ? (mr_like_ ? "mr_skin" : "ct_skin") : c.preset;
      // Re-read on every change, so that an edited file takes effect with any reconfigure.
      const TransferFunction tf = readTransferFunction(presetFile(presets_dir_, preset));
      const std::string text = formatTransferFunction(tf);
      if (text != preset_text_) {
        caster_->setTransferFunction(tf);
        preset_iso_ = float(tf.absolute(caster_->minValue(), caster_->maxValue()).iso);
        preset_text_ = text;
        NODELET_INFO("volume_renderer: transfer function %s", tf.name.c_str());
      }
    } catch (const std::exception& e) {
      NODELET_ERROR("volume_renderer: %s; keeping the previous settings", e.what());
      return;
    }
    o.step_mm = c.step_mm;
    o.iso_value = c.use_preset_iso ? preset_iso_ : float(c.iso_value);
    o.kappa_t = float(c.kappa_t);
    o.kappa_s = float(c.kappa_s);
    o.tricubic = c.tricubic;
    o.jitter = c.jitter;
    o.empty_space_skipping = c.empty_space_skipping;
    o.early_termination = c.early_termination;
    o.adaptive = c.adaptive;
    o.clip_box = c.clip_box;
    o.clip_min = Eigen::Vector3d(c.clip_min_x, c.clip_min_y, c.clip_min_z);
    o.clip_max = Eigen::Vector3d(c.clip_max_x, c.clip_max_y, c.clip_max_z);
    o.occlude_clipped_interior = c.occlude_clipped_interior;
    o.threads = c.threads;
    options_ = o;
    light_exposure_ = c.light_exposure;
    configured_ = true;
  }

  void onSh(const marvis_msgs::SphericalHarmonics::ConstPtr& msg) {
    marvis_lighting::ShCoefficients sh;
    for (int i = 0; i < marvis_lighting::kShCount; ++i) sh.rgb[i] = Eigen::Vector3d(msg->red[i], msg->green[i], msg->blue[i]);
    marvis_lighting::DominantLight dominant;
    dominant.direction = Eigen::Vector3d(msg->dominant_direction.x, msg->dominant_direction.y, msg->dominant_direction.z);
    dominant.colour = Eigen::Vector3d(msg->dominant_color.r, msg->dominant_color.g, msg->dominant_color.b);
    if (!(dominant.direction.norm() > 0)) dominant.direction = Eigen::Vector3d::UnitZ();
    std::lock_guard<std::mutex> lock(light_mutex_);
    sh_ = sh;
    dominant_ = dominant;
    sh_frame_ = msg->header.frame_id;
    have_sh_ = true;
  }

  // The SH light in the camera's frame (rotated with tf when the estimate is in another).
  bool currentLight(const std::string& camera_frame, const ros::Time& stamp, SceneLight& light) {
    std::lock_guard<std::mutex> lock(light_mutex_);
    if (!have_sh_) return false;
    marvis_lighting::ShCoefficients sh = sh_;
    marvis_lighting::DominantLight dominant = dominant_;
    if (!sh_frame_.empty() && sh_frame_ != camera_frame) {
      try {
        const Eigen::Matrix3d R_sh_camera =
            tf2::transformToEigen(tf_buffer_.lookupTransform(sh_frame_, camera_frame, stamp, ros::Duration(tf_timeout_)))
                .linear();
        sh = marvis_lighting::rotated(sh, R_sh_camera);
        dominant.direction = R_sh_camera.transpose() * dominant.direction;
      } catch (const tf2::TransformException& e) {
        NODELET_WARN_THROTTLE(2.0, "volume_renderer: lighting frame %s: %s; headlight", sh_frame_.c_str(), e.what());
        return false;
      }
    }
    light = sceneLightFromSh(sh, dominant, light_exposure_);
    return true;
  }

  void onImage(const sensor_msgs::ImageConstPtr& image, const sensor_msgs::CameraInfoConstPtr& info) {
    if (!configured_) return;
    cv_bridge::CvImageConstPtr colour;
    try {
      colour = cv_bridge::toCvShare(image, sensor_msgs::image_encodings::RGB8);
    } catch (const cv_bridge::Exception& e) {
      NODELET_WARN_THROTTLE(2.0, "volume_renderer: colour image: %s", e.what());
      return;
    }
    PinholeCamera camera;
    camera.width = int(info->width);
    camera.height = int(info->height);
    camera.fx = info->K[0];
    camera.fy = info->K[4];
    camera.cx = info->K[2];
    camera.cy = info->K[5];
    if (camera.width != colour->image.cols || camera.height != colour->image.rows || !(camera.fx > 0) || !(camera.fy > 0)) {
      NODELET_WARN_THROTTLE(2.0, "volume_renderer: camera_info does not match the image; skipped");
      return;
    }
    Eigen::Isometry3d camera_from_volume;
    try {
      camera_from_volume = tf2::transformToEigen(
          tf_buffer_.lookupTransform(image->header.frame_id, volume_frame_, image->header.stamp, ros::Duration(tf_timeout_)));
    } catch (const tf2::TransformException& e) {
      NODELET_WARN_THROTTLE(2.0, "volume_renderer: no pose of %s in %s: %s", volume_frame_.c_str(),
                            image->header.frame_id.c_str(), e.what());
      return;
    }
    std::lock_guard<std::mutex> lock(render_mutex_);
    SceneLight light;
    caster_->setLight(currentLight(image->header.frame_id, image->header.stamp, light) ? light : SceneLight::headlight());
    RenderOptions options = options_;
    options.jitter_seed = image->header.seq;
    try {
      caster_->render(camera, camera_from_volume, options, result_);
    } catch (const std::exception& e) {
      NODELET_ERROR_THROTTLE(2.0, "volume_renderer: %s", e.what());
      return;
    }
    cv::Mat augmented;
    blendOver(result_.rgba, colour->image, augmented);
    image_pub_.publish(cv_bridge::CvImage(image->header, sensor_msgs::image_encodings::RGBA8, toRgba8(result_.rgba)).toImageMsg());
    depth_pub_.publish(cv_bridge::CvImage(image->header, sensor_msgs::image_encodings::TYPE_32FC1, result_.depth).toImageMsg());
    augmented_pub_.publish(cv_bridge::CvImage(image->header, sensor_msgs::image_encodings::RGB8, augmented).toImageMsg());
    if (!snapshot_dir_.empty() && snapshot_every_ > 0 && rendered_++ % snapshot_every_ == 0) {
      cv::Mat bgr;
      cv::cvtColor(augmented, bgr, cv::COLOR_RGB2BGR);
      char name[64];
      std::snprintf(name, sizeof name, "/augmented_%04d.png", rendered_ - 1);
      if (!cv::imwrite(snapshot_dir_ + name, bgr)) NODELET_WARN_ONCE("volume_renderer: cannot write %s", (snapshot_dir_ + name).c_str());
    }
  }

  std::unique_ptr<RayCaster> caster_;
  RenderOptions options_;
  RenderResult result_;
  std::string presets_dir_, volume_frame_, head_frame_, preset_text_;
  float preset_iso_ = 0;
  bool mr_like_ = false, publish_placement_ = true;
  std::atomic<bool> configured_{false};
  double tf_timeout_ = 0.05, light_exposure_ = 1.0;
  std::string snapshot_dir_;
  int snapshot_every_ = 30, rendered_ = 0;
  std::mutex render_mutex_, light_mutex_;
  boost::recursive_mutex config_mutex_;
  marvis_lighting::ShCoefficients sh_;
  marvis_lighting::DominantLight dominant_;
  std::string sh_frame_;
  bool have_sh_ = false;
  tf2_ros::Buffer tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;
  std::unique_ptr<tf2_ros::StaticTransformBroadcaster> static_broadcaster_;
  std::unique_ptr<image_transport::ImageTransport> it_;
  image_transport::CameraSubscriber camera_sub_;
  image_transport::Publisher image_pub_, depth_pub_, augmented_pub_;
  ros::Subscriber sh_sub_;
  std::unique_ptr<dynamic_reconfigure::Server<VolumeRendererConfig>> reconfigure_;
};

}  // namespace marvis_render

PLUGINLIB_EXPORT_CLASS(marvis_render::VolumeRendererNodelet, nodelet::Nodelet)
