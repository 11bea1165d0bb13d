// Registration: places the medical volume on the patient. Publishes tf head_frame ->
// volume_frame (patient_head -> medical_volume by default, static: it changes only when the
// placement does) and, latched, marvis/registration/status (the placement with its scale,
// residual and how it was found). The work lives in the ROS-free registration library.
//
// The volume's skin is extracted once at start (in a worker thread). When the tracker
// publishes its frozen reference model (marvis/reference/model: PointCloud2 with normals, in
// head_frame) the volume is registered automatically: Algorithm 2, then trimmed ICP from
// several starts. The result is saved to ~registration_file (next to the model) and loaded
// from it at start, so that a restarted node places the volume at once; a saved placement is
// used only for the model it was made for (the model's fingerprint). A registration that does
// not converge is reported with its residual and the last good placement stays.
//
// The user fine-tunes the placement with an interactive marker in rviz
// (marvis/registration/marker: move, turn; scale, re-register and save from its menu) or with
// the services ~set_registration / ~get_registration; ~register re-runs the automatic one.
#include <marvis_msgs/node_params.h>
#include <marvis_msgs/frame_memory.h>
#include <marvis_msgs/stage_diagnostics.h>
#include "marvis_render/registration.hpp"
#include "marvis_render/registration_file.hpp"
#include "marvis_render/render_setup.hpp"
#include "marvis_render/volume_io.hpp"

#include <geometry_msgs/TransformStamped.h>
#include <interactive_markers/interactive_marker_server.h>
#include <interactive_markers/menu_handler.h>
#include <marvis_msgs/GetRegistration.h>
#include <marvis_msgs/Register.h>
#include <marvis_msgs/RegistrationStatus.h>
#include <marvis_msgs/SetRegistration.h>
#include <marvis_msgs/stage_timing.h>
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>
#include <ros/package.h>
#include <ros/ros.h>
#include <sensor_msgs/PointCloud2.h>
#include <sensor_msgs/point_cloud2_iterator.h>
#include <tf2_eigen/tf2_eigen.h>
#include <tf2_ros/static_transform_broadcaster.h>

#include <chrono>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <fstream>
#include <future>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

namespace marvis_render {

namespace {

// The model cloud: x y z and normal_x normal_y normal_z (float32). Throws std::runtime_error.
OrientedPoints orientedPointsOf(const sensor_msgs::PointCloud2& cloud) {
  bool xyz = false, normals = false;
  for (const auto& f : cloud.fields) {
    xyz |= f.name == "x";
    normals |= f.name == "normal_x";
  }
  if (!xyz || !normals) throw std::runtime_error("the model cloud needs fields x y z and normal_x normal_y normal_z");
  OrientedPoints out;
  sensor_msgs::PointCloud2ConstIterator<float> p(cloud, "x"), n(cloud, "normal_x");
  for (; p != p.end(); ++p, ++n) {
    const Eigen::Vector3f x(p[0], p[1], p[2]), m(n[0], n[1], n[2]);
    if (!x.allFinite() || !m.allFinite() || !(m.norm() > 0)) continue;
    out.points.push_back(x);
    out.normals.push_back(m.normalized());
  }
  return out;
}

const char* sourceName(std::uint8_t s) {
  switch (s) {
    case marvis_msgs::RegistrationStatus::COARSE:
      return "coarse";
    case marvis_msgs::RegistrationStatus::AUTOMATIC:
      return "automatic";
    case marvis_msgs::RegistrationStatus::USER:
      return "user";
    case marvis_msgs::RegistrationStatus::SAVED:
      return "saved";
  }
  return "none";
}

}  // namespace

class RegistrationNodelet : public nodelet::Nodelet {
 public:
  ~RegistrationNodelet() override {
    {
      std::lock_guard<std::mutex> lock(jobs_mutex_);
      stopping_ = true;
    }
    jobs_cv_.notify_all();
    if (worker_.joinable()) worker_.join();
  }

 private:
  struct Job {
    bool coarse_only = false;
    std::shared_ptr<std::promise<marvis_msgs::Register::Response>> reply;  // null: automatic, nobody waits
  };

  void onInit() override {
    marvis_msgs::keepFreedMemoryForReuse();
    ros::NodeHandle& nh = getNodeHandle();
    ros::NodeHandle& pnh = getPrivateNodeHandle();
    diagnostics_ = std::make_unique<marvis_msgs::StageDiagnostics>(nh, pnh, getName(), "registration");
    diagnostics_->setState(diagnostic_msgs::DiagnosticStatus::WARN,
                           "no placement yet: waiting for the reference model");
    marvis_msgs::NodeParams params(pnh);
    params.read("volume", volume_path_, std::string());
    params.read("series_uid", volume_options_.series_uid,
                std::string());  // a DICOM folder's series; empty: the largest
    params.read("value_offset", value_offset_, 0.0);
    params.read("presets_dir", presets_dir_, ros::package::getPath("marvis_render") + "/transfer_functions");
    params.read("preset", preset_, std::string());
    params.read("iso_value", iso_param_, std::nan(""));
    const std::string anterior = params.get("anterior", "-y"), superior = params.get("superior", "+z");
    params.read("estimate_scale", estimate_scale_, false);
    params.read("head_frame", head_frame_, std::string("patient_head"));
    params.read("volume_frame", volume_frame_, std::string("medical_volume"));
    params.read("registration_file", registration_file_, std::string());
    params.read("auto_register", auto_register_, true);
    params.read("closing_voxels", closing_voxels_, 2);
    params.read("skin_spacing_mm", skin_spacing_mm_, 1.0);
    params.read("interactive_marker", interactive_, true);
    params.require(std::isfinite(value_offset_), "~value_offset must be finite");
    params.finiteOrNan("iso_value", iso_param_);
    params.notEmpty("head_frame", head_frame_);
    params.notEmpty("volume_frame", volume_frame_);
    params.require(head_frame_ != volume_frame_,
                   "~head_frame and ~volume_frame must differ (both are '" + head_frame_ + "')");
    params.atLeast("closing_voxels", closing_voxels_, 0);
    params.positive("skin_spacing_mm", skin_spacing_mm_);
    params.check("~anterior", [&] { anatomy_.anterior = axisFromName(anterior); });
    params.check("~superior", [&] { anatomy_.superior = axisFromName(superior); });
    if (params.ok()) params.check("~anterior and ~superior", [&] { presetRotation(anatomy_); });
    if (!params.accept(getName(), diagnostics_.get())) return;
    status_pub_ = nh.advertise<marvis_msgs::RegistrationStatus>("marvis/registration/status", 1, true);
    timing_pub_ = nh.advertise<marvis_msgs::StageTiming>("marvis/timing", 10);
    register_srv_ = pnh.advertiseService("register", &RegistrationNodelet::onRegister, this);
    set_srv_ = pnh.advertiseService("set_registration", &RegistrationNodelet::onSet, this);
    get_srv_ = pnh.advertiseService("get_registration", &RegistrationNodelet::onGet, this);
    if (interactive_) setUpMarker();
    loadSaved();
    worker_ = std::thread([this] { work(); });
    model_sub_ = nh.subscribe("marvis/reference/model", 1, &RegistrationNodelet::onModel, this);
  }

  // --- the volume's skin, prepared once ------------------------------------------------------

  bool prepare() {
    const auto t0 = std::chrono::steady_clock::now();
    try {
      if (volume_path_.empty()) throw VolumeReadError("parameter ~volume is empty");
      Volume volume = readVolume(volume_path_, volume_options_);
      if (value_offset_ != 0)
        for (float& v : volume.data) v += float(value_offset_);
      float iso = float(iso_param_);
      std::string iso_from = "~iso_value";
      if (!std::isfinite(iso)) {
        const std::string preset = preset_.empty() ? defaultPreset(volume) : preset_;
        iso = presetIsoValue(presets_dir_, preset, volume);
        iso_from = "the skin of preset " + preset;
      }
      SkinSurfaceParams sp;
      sp.iso_value = iso;
      sp.closing_voxels = closing_voxels_;
      sp.min_spacing_mm = float(skin_spacing_mm_);
      OrientedPoints skin = extractSkinSurface(volume, sp);
      if (skin.size() < 100)
        throw std::runtime_error("the volume has no skin at iso-value " + std::to_string(iso) + " (" + iso_from +
                                 "): " + std::to_string(skin.size()) + " surface points; set ~iso_value or ~preset");
      Eigen::AlignedBox3f box;
      for (const auto& p : skin.points) box.extend(p);
      auto reg = std::make_unique<SkinRegistration>(std::move(skin));
      std::lock_guard<std::mutex> lock(mutex_);
      skin_centre_ = box.center().cast<double>();
      registration_ = std::move(reg);
      NODELET_INFO("registration: %s, skin at %.1f (%s): %zu points, prepared in %.2f s", volume.description.c_str(),
                   iso, iso_from.c_str(), registration_->skin().size(),
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      return true;
    } catch (const std::exception& e) {
      NODELET_ERROR(
          "registration: cannot prepare the volume's skin: %s; no automatic registration "
          "(a placement set by service or loaded from a file still works)",
          e.what());
      std::lock_guard<std::mutex> lock(mutex_);
      prepare_error_ = e.what();
      if (status_.source == marvis_msgs::RegistrationStatus::NONE) {  // tell late subscribers too
        status_.header.stamp = ros::Time::now();
        status_.message = "cannot prepare the volume's skin: " + prepare_error_;
        status_pub_.publish(status_);
      }
      diagnostics_->setValue("automatic registration", "unavailable: " + prepare_error_);
      return false;
    }
  }

  // --- jobs: automatic registrations, one at a time, off the callback threads ---------------

  void work() {
    const bool prepared = prepare();
    while (true) {
      Job job;
      {
        std::unique_lock<std::mutex> lock(jobs_mutex_);
        jobs_cv_.wait(lock, [&] { return stopping_ || !jobs_.empty(); });
        if (stopping_) return;
        job = jobs_.front();
        jobs_.pop_front();
      }
      marvis_msgs::Register::Response reply;
      if (!prepared) {
        std::lock_guard<std::mutex> lock(mutex_);
        reply.message = "the volume's skin could not be prepared: " + prepare_error_;
      } else {
        reply = registerNow(job.coarse_only);
      }
      if (job.reply) job.reply->set_value(reply);
    }
  }

  void enqueue(const Job& job) {
    {
      std::lock_guard<std::mutex> lock(jobs_mutex_);
      jobs_.push_back(job);
    }
    jobs_cv_.notify_one();
  }

  marvis_msgs::Register::Response registerNow(bool coarse_only) {
    marvis_msgs::Register::Response reply;
    std::shared_ptr<const OrientedPoints> model;
    ros::Time model_stamp;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      model = model_;
      model_stamp = model_stamp_;
    }
    if (!model || model->empty()) {
      reply.message = "no reference model yet (marvis/reference/model): reconstruct or load one first";
      NODELET_WARN("registration: %s", reply.message.c_str());
      return reply;
    }
    const auto t0 = std::chrono::steady_clock::now();
    try {
      CoarseParams cp;
      cp.anatomy = anatomy_;
      cp.estimate_scale = estimate_scale_;
      const Placement coarse = coarseRegistration(*model, registration_->skin(), cp);
      {
        std::lock_guard<std::mutex> lock(mutex_);
        coarse_ = coarse;
      }
      RegistrationResult r;
      if (!coarse_only) {
        FineParams fp;
        fp.estimate_scale = estimate_scale_;
        r = registration_->refine(*model, coarse, fp);
      }
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      std_msgs::Header frame;
      frame.stamp = model_stamp;
      timing_pub_.publish(
          marvis_msgs::stageTiming(frame, "registration", ros::Time::now() - ros::Duration(ms / 1000), ms));
      std::lock_guard<std::mutex> lock(mutex_);
      if (coarse_only || r.converged) {
        apply(coarse_only ? coarse : r.placement,
              coarse_only ? marvis_msgs::RegistrationStatus::COARSE : marvis_msgs::RegistrationStatus::AUTOMATIC,
              coarse_only || r.converged, r.rms_mm, r.inlier_ratio, ms,
              coarse_only ? "coarse registration (Algorithm 2)" : "automatic registration " + r.message);
        save();
        reply.success = true;
        reply.message = status_.message;
        NODELET_INFO("registration: %s; total %.0f ms", status_.message.c_str(), ms);
      } else if (status_.source == marvis_msgs::RegistrationStatus::NONE) {
        apply(coarse, marvis_msgs::RegistrationStatus::COARSE, false, r.rms_mm, r.inlier_ratio, ms,
              "fine registration " + r.message + "; showing the coarse placement (Algorithm 2)");
        reply.message = status_.message;
        NODELET_WARN("registration: %s: check the volume's ~iso_value, ~anterior and ~superior, or place it by hand",
                     status_.message.c_str());
      } else {
        reply.message =
            "fine registration " + r.message + "; keeping the last good placement (" + sourceName(status_.source) + ")";
        NODELET_WARN("registration: %s", reply.message.c_str());
      }
      reply.rms_mm = float(r.rms_mm);
      reply.inlier_ratio = float(r.inlier_ratio);
    } catch (const std::exception& e) {
      reply.message = std::string("registration failed: ") + e.what();
      NODELET_ERROR("registration: %s", reply.message.c_str());
    }
    return reply;
  }

  // --- the model -------------------------------------------------------------------------------

  void onModel(const sensor_msgs::PointCloud2ConstPtr& cloud) {
    if (!cloud->header.frame_id.empty() && cloud->header.frame_id != head_frame_)
      NODELET_WARN("registration: the model is in frame %s, not %s: the placement is published in %s",
                   cloud->header.frame_id.c_str(), head_frame_.c_str(), head_frame_.c_str());
    OrientedPoints model;
    try {
      model = orientedPointsOf(*cloud);
    } catch (const std::exception& e) {
      NODELET_ERROR("registration: bad model on %s: %s", model_sub_.getTopic().c_str(), e.what());
      return;
    }
    std::lock_guard<std::mutex> lock(mutex_);
    if (model.empty()) {
      model_.reset();
      NODELET_INFO("registration: the reference model was cleared; waiting for a new one");
      return;
    }
    model_ = std::make_shared<const OrientedPoints>(std::move(model));
    model_stamp_ = cloud->header.stamp;
    fingerprint_ = ModelFingerprint::of(*model_);
    NODELET_INFO("registration: reference model of %zu points", model_->size());
    if (saved_ && saved_->model.matches(fingerprint_)) {
      NODELET_INFO("registration: the saved registration (%s) belongs to this model: using it", saved_->source.c_str());
      return;
    }
    if (saved_)
      NODELET_WARN(
          "registration: the saved registration in %s belongs to another model (%zu points, this one %zu): "
          "registering again",
          registration_file_.c_str(), saved_->model.points, fingerprint_.points);
    saved_.reset();
    if (auto_register_) enqueue(Job{});
  }

  // --- placement: tf, status, marker, file -------------------------------------------------------

  // A placement as a message: its rigid part and its scale.
  static void setPlacement(const Placement& p, geometry_msgs::Transform& rigid, geometry_msgs::Vector3& scale) {
    Eigen::Isometry3d r = Eigen::Isometry3d::Identity();
    r.linear() = p.rotation;
    r.translation() = p.translation;
    rigid = tf2::eigenToTransform(r).transform;
    scale.x = p.scale.x();
    scale.y = p.scale.y();
    scale.z = p.scale.z();
  }

  // The placement on /diagnostics: none yet, or only the coarse one, is a warning (the volume
  // is not shown, or shown roughly). Caller holds mutex_.
  void reportPlacement() {
    using marvis_msgs::RegistrationStatus;
    diagnostics_->output(ros::Time());
    const bool placed = status_.source == RegistrationStatus::AUTOMATIC || status_.source == RegistrationStatus::USER ||
                        status_.source == RegistrationStatus::SAVED;
    diagnostics_->setState(
        placed ? diagnostic_msgs::DiagnosticStatus::OK : diagnostic_msgs::DiagnosticStatus::WARN,
        status_.message.empty() ? std::string(placed ? "placed" : "no placement yet") : status_.message);
    diagnostics_->setValue("residual (mm)", marvis_msgs::StageDiagnostics::fixed(status_.rms_mm, 2));
    diagnostics_->setValue("inliers within 3 mm",
                           marvis_msgs::StageDiagnostics::fixed(status_.inlier_ratio * 100) + " %");
  }

  // Caller holds mutex_.
  void apply(const Placement& p, std::uint8_t source, bool converged, double rms_mm, double inlier_ratio, double ms,
             const std::string& message, bool update_marker = true) {
    placement_ = p;
    status_.header.stamp = ros::Time::now();
    status_.source = source;
    status_.head_frame = head_frame_;
    status_.volume_frame = volume_frame_;
    setPlacement(p, status_.transform, status_.scale);
    setPlacement(coarse_, status_.coarse_transform, status_.coarse_scale);
    status_.converged = converged;
    status_.rms_mm = float(rms_mm);
    status_.inlier_ratio = float(inlier_ratio);
    status_.registration_ms = float(ms);
    status_.message = message;
    geometry_msgs::TransformStamped t;
    t.transform = status_.transform;
    t.header.stamp = status_.header.stamp;
    t.header.frame_id = head_frame_;
    t.child_frame_id = volume_frame_;
    broadcaster_.sendTransform(t);
    status_pub_.publish(status_);
    reportPlacement();
    if (update_marker) updateMarker();  // not while the user drags it
  }

  // Caller holds mutex_.
  void save() {
    if (registration_file_.empty()) {
      NODELET_WARN_ONCE("registration: ~registration_file is empty: the placement is not saved");
      return;
    }
    SavedRegistration s;
    s.placement = placement_;
    s.source = status_.source == marvis_msgs::RegistrationStatus::USER     ? "user"
               : status_.source == marvis_msgs::RegistrationStatus::COARSE ? "coarse"
                                                                           : "automatic";
    s.rms_mm = status_.rms_mm;
    s.inlier_ratio = status_.inlier_ratio;
    s.model = fingerprint_;
    s.volume = volume_path_;
    try {
      const std::filesystem::path folder = std::filesystem::path(registration_file_).parent_path();
      if (!folder.empty()) std::filesystem::create_directories(folder);
      saveRegistration(registration_file_, s);
      NODELET_INFO("registration: saved to %s", registration_file_.c_str());
    } catch (const std::exception& e) {
      NODELET_ERROR("registration: %s", e.what());
    }
  }

  void loadSaved() {
    if (registration_file_.empty() || !std::ifstream(registration_file_).good()) return;
    try {
      SavedRegistration s = loadRegistration(registration_file_);
      std::lock_guard<std::mutex> lock(mutex_);
      fingerprint_ = s.model;
      apply(s.placement, marvis_msgs::RegistrationStatus::SAVED, true, s.rms_mm, s.inlier_ratio, 0,
            "loaded from " + registration_file_ + " (" + s.source + ")");
      NODELET_INFO("registration: %s", status_.message.c_str());
      saved_ = std::move(s);
    } catch (const std::exception& e) {
      NODELET_ERROR("registration: ignoring the saved registration: %s", e.what());
    }
  }

  // --- services ------------------------------------------------------------------------------------

  bool onRegister(marvis_msgs::Register::Request& req, marvis_msgs::Register::Response& res) {
    auto promise = std::make_shared<std::promise<marvis_msgs::Register::Response>>();
    auto reply = promise->get_future();
    enqueue(Job{bool(req.coarse_only), promise});
    if (reply.wait_for(std::chrono::seconds(60)) != std::future_status::ready) {
      res.message = "the registration did not finish within 60 s";
      return true;
    }
    res = reply.get();
    return true;
  }

  bool onSet(marvis_msgs::SetRegistration::Request& req, marvis_msgs::SetRegistration::Response& res) {
    const auto& q = req.transform.rotation;
    const Eigen::Quaterniond rotation(q.w, q.x, q.y, q.z);
    const Eigen::Vector3d t(req.transform.translation.x, req.transform.translation.y, req.transform.translation.z);
    Eigen::Vector3d s(req.scale.x, req.scale.y, req.scale.z);
    std::lock_guard<std::mutex> lock(mutex_);
    if (s.isZero()) s = placement_.scale;
    try {
      if (!rotation.coeffs().allFinite() || std::abs(rotation.norm() - 1) > 1e-3)
        throw std::invalid_argument("the rotation is not a unit quaternion (norm " + std::to_string(rotation.norm()) +
                                    ")");
      if (!(s.minCoeff() > 0) || !s.allFinite())
        throw std::invalid_argument("the scale must be positive along every axis");
      Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
      m.topLeftCorner<3, 3>() = rotation.normalized().toRotationMatrix() * s.asDiagonal();
      m.topRightCorner<3, 1>() = t;
      const Placement p = Placement::fromMatrix(m);
      apply(p, marvis_msgs::RegistrationStatus::USER, true, 0, 0, 0, "set by the user (service)");
      save();
      res.success = true;
      res.message = "placement set and saved";
    } catch (const std::exception& e) {
      res.success = false;
      res.message = std::string("refused: ") + e.what() + "; the placement is unchanged";
      NODELET_ERROR("registration: set_registration %s", res.message.c_str());
    }
    return true;
  }

  bool onGet(marvis_msgs::GetRegistration::Request&, marvis_msgs::GetRegistration::Response& res) {
    std::lock_guard<std::mutex> lock(mutex_);
    res.status = status_;
    res.success = status_.source != marvis_msgs::RegistrationStatus::NONE;
    return true;
  }

  // --- the interactive marker ------------------------------------------------------------------------

  void setUpMarker() {
    marker_server_ =
        std::make_unique<interactive_markers::InteractiveMarkerServer>("marvis/registration/marker", "", true);
    menu_.insert("Register automatically", [this](const auto&) { enqueue(Job{}); });
    menu_.insert("Scale +2 %", [this](const auto&) { scaleBy(1.02); });
    menu_.insert("Scale -2 %", [this](const auto&) { scaleBy(1 / 1.02); });
    menu_.insert("Scale 1 (rigid)", [this](const auto&) { scaleBy(0); });
    menu_.insert("Save", [this](const auto&) {
      std::lock_guard<std::mutex> lock(mutex_);
      save();
    });
  }

  void scaleBy(double factor) {
    std::lock_guard<std::mutex> lock(mutex_);
    Placement p = placement_;
    // Scale about the volume's centre, so that it stays where it is.
    const Eigen::Vector3d centre = p.matrix() * skin_centre_;
    p.scale = factor > 0 ? Eigen::Vector3d(p.scale * factor) : Eigen::Vector3d::Ones();
    p.translation += centre - p.matrix() * skin_centre_;
    apply(p, marvis_msgs::RegistrationStatus::USER, true, 0, 0, 0, "scaled by the user");
    save();
  }

  void onMarkerFeedback(const visualization_msgs::InteractiveMarkerFeedbackConstPtr& f) {
    if (f->event_type != visualization_msgs::InteractiveMarkerFeedback::POSE_UPDATE &&
        f->event_type != visualization_msgs::InteractiveMarkerFeedback::MOUSE_UP)
      return;
    Eigen::Isometry3d marker;
    tf2::fromMsg(f->pose, marker);
    std::lock_guard<std::mutex> lock(mutex_);
    Placement p = placement_;
    p.rotation = marker.linear();
    p.translation = marker.translation() - p.rotation * (p.scale.asDiagonal() * skin_centre_);
    apply(p, marvis_msgs::RegistrationStatus::USER, true, 0, 0, 0, "moved by the user (interactive marker)", false);
    if (f->event_type == visualization_msgs::InteractiveMarkerFeedback::MOUSE_UP) save();
  }

  // Caller holds mutex_. The marker sits at the volume's centre, turned as the volume is.
  void updateMarker() {
    if (!marker_server_) return;
    visualization_msgs::InteractiveMarker m;
    m.header.frame_id = head_frame_;
    m.name = "medical_volume";
    m.description = "volume placement (right-click: menu)";
    m.scale = 0.25;
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = placement_.rotation;
    pose.translation() = placement_.matrix() * skin_centre_;
    m.pose = tf2::toMsg(pose);
    const char* names[3] = {"x", "y", "z"};
    for (int a = 0; a < 3; ++a) {
      visualization_msgs::InteractiveMarkerControl c;
      c.orientation.w = M_SQRT1_2;  // the control's x axis along the marker's axis a
      c.orientation.x = a == 0 ? M_SQRT1_2 : 0;
      c.orientation.y = a == 2 ? M_SQRT1_2 : 0;
      c.orientation.z = a == 1 ? M_SQRT1_2 : 0;
      c.orientation_mode = visualization_msgs::InteractiveMarkerControl::INHERIT;
      c.name = std::string("move_") + names[a];
      c.interaction_mode = visualization_msgs::InteractiveMarkerControl::MOVE_AXIS;
      m.controls.push_back(c);
      c.name = std::string("rotate_") + names[a];
      c.interaction_mode = visualization_msgs::InteractiveMarkerControl::ROTATE_AXIS;
      m.controls.push_back(c);
    }
    visualization_msgs::InteractiveMarkerControl menu;
    menu.interaction_mode = visualization_msgs::InteractiveMarkerControl::MENU;
    menu.always_visible = true;
    menu.name = "menu";
    visualization_msgs::Marker sphere;
    sphere.type = visualization_msgs::Marker::SPHERE;
    sphere.scale.x = sphere.scale.y = sphere.scale.z = 0.02;
    sphere.color.r = 1.0f;
    sphere.color.g = 0.6f;
    sphere.color.b = 0.1f;
    sphere.color.a = 0.8f;
    menu.markers.push_back(sphere);
    m.controls.push_back(menu);
    marker_server_->insert(m, [this](const auto& f) { onMarkerFeedback(f); });
    menu_.apply(*marker_server_, m.name);
    marker_server_->applyChanges();
  }

  VolumeReadOptions volume_options_;
  std::string volume_path_, presets_dir_, preset_, head_frame_, volume_frame_, registration_file_;
  double value_offset_ = 0, iso_param_ = 0, skin_spacing_mm_ = 1.0;
  int closing_voxels_ = 2;
  bool estimate_scale_ = false, auto_register_ = true, interactive_ = true;
  VolumeAnatomy anatomy_;

  std::unique_ptr<marvis_msgs::StageDiagnostics> diagnostics_;
  std::mutex mutex_;  // guards everything below up to the jobs
  std::unique_ptr<SkinRegistration> registration_;
  Eigen::Vector3d skin_centre_ = Eigen::Vector3d::Zero();
  std::shared_ptr<const OrientedPoints> model_;
  ros::Time model_stamp_;
  ModelFingerprint fingerprint_;
  std::optional<SavedRegistration> saved_;
  Placement placement_, coarse_;
  marvis_msgs::RegistrationStatus status_;
  std::string prepare_error_;

  std::mutex jobs_mutex_;
  std::condition_variable jobs_cv_;
  std::deque<Job> jobs_;
  bool stopping_ = false;
  std::thread worker_;

  ros::Publisher status_pub_, timing_pub_;
  ros::Subscriber model_sub_;
  ros::ServiceServer register_srv_, set_srv_, get_srv_;
  tf2_ros::StaticTransformBroadcaster broadcaster_;
  std::unique_ptr<interactive_markers::InteractiveMarkerServer> marker_server_;
  interactive_markers::MenuHandler menu_;
};

}  // namespace marvis_render

PLUGINLIB_EXPORT_CLASS(marvis_render::RegistrationNodelet, nodelet::Nodelet)
