// ArBench: the live AR benchmark (make bench-ar). Loaded into the same nodelet manager as the
// chain (launch/bench_ar.launch), it acts as the sensor, replaying recordings at 30 Hz of wall
// time and stamping each image with the time it is published, as a driver would: the depth
// frame first, the colour image as long after it as in the recording (12 ms); and it
// scores what comes out. The graph gets the camera's topics and static frames only: the
// recordings' ground truth (head poses, the volume's true placement) stays in this nodelet,
// which scores the chain's tf against it with its own skin points (marvis_sim's HeadModel,
// not the registration's skin).
//
// Per phase (bag): augmented images per second, the share of input frames with no augmented
// image, latency from the colour image's stamp to the augmented image's arrival here (p50 / p95 /
// max), per-stage times (marvis/timing), the process's CPU and memory. On the last phase
// (live) the overlay error through the chain, T_live * T_med against the truth on the skin,
// with the automatic and with the coarse placement. Then the registration alone: from the
// tracker's saved model, error after coarse and fine against the placement that the truth
// implies, and from 20 starts turned 30 deg and moved 30 mm (~registration_study). With
// ~score_occlusion, on a phase whose recording has the true occluder masks: where the hand
// hides the drawn volume, the share of pixels that show the camera image, and the IoU of the
// compositor's occlusion mask with the truth there. The recording's background is published
// on marvis/background/image, as BackgroundCapture would. Writes JSON and shuts down.
#include "marvis_render/registration.hpp"
#include "marvis_render/render_setup.hpp"
#include "marvis_render/volume_io.hpp"
#include "marvis_sim/ar_metrics.hpp"
#include "marvis_sim/head_model.hpp"
#include "marvis_sim/recording.hpp"
#include "marvis_sim/trajectory_metrics.hpp"
#include "marvis_tracking/marching_cubes.hpp"

#include <geometry_msgs/PoseStamped.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <marvis_msgs/node_params.h>
#include <marvis_msgs/RegistrationStatus.h>
#include <marvis_msgs/StageTiming.h>
#include <marvis_msgs/TrackingStatus.h>
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>
#include <ros/package.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <tf2_eigen/tf2_eigen.h>
#include <tf2_msgs/TFMessage.h>
#include <tf2_ros/static_transform_broadcaster.h>
#include <tf2_ros/transform_listener.h>

#include <algorithm>
#include <condition_variable>
#include <deque>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <atomic>
#include <chrono>
#include <fstream>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <thread>
#include <unistd.h>

namespace marvis_sim {

namespace {

bool isGroundTruth(const std::string& frame) {
  return frame.size() > 3 && frame.compare(frame.size() - 3, 3, "_gt") == 0;
}

// User + system CPU seconds of this process, and its resident memory now and at its peak (MB).
double processCpuSeconds() {
  std::ifstream f("/proc/self/stat");
  std::string s((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::istringstream rest(s.substr(s.rfind(')') + 2));
  std::string field;
  double utime = 0, stime = 0;
  for (int i = 3; i <= 15 && rest >> field; ++i) {
    if (i == 14) utime = std::stod(field);
    if (i == 15) stime = std::stod(field);
  }
  return (utime + stime) / double(sysconf(_SC_CLK_TCK));
}

double statusMb(const std::string& key) {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind(key + ":", 0) == 0) return std::stod(line.substr(key.size() + 1)) / 1024.0;
  return 0;
}

std::string json(double v) {
  if (!std::isfinite(v)) return "null";
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

Eigen::Affine3d affineOf(const geometry_msgs::Transform& t, const geometry_msgs::Vector3& scale) {
  Eigen::Affine3d a = Eigen::Affine3d::Identity();
  a.linear() = Eigen::Quaterniond(t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z).toRotationMatrix() *
               Eigen::Vector3d(scale.x, scale.y, scale.z).asDiagonal();
  a.translation() = Eigen::Vector3d(t.translation.x, t.translation.y, t.translation.z);
  return a;
}

geometry_msgs::Vector3 unitScale() {
  geometry_msgs::Vector3 s;
  s.x = s.y = s.z = 1;
  return s;
}

}  // namespace

class ArBenchNodelet : public nodelet::Nodelet {
 public:
  ~ArBenchNodelet() override {
    stop_ = true;
    if (player_.joinable()) player_.join();
  }

 private:
  // One frame as the graph received it.
  struct InputFrame {
    int phase = 0;
    ros::Time stamp;        // the colour image's new stamp (its publish time)
    ros::Time depth_stamp;  // the depth frame's (published first, as a Kinect delivers)
    Eigen::Isometry3d camera_from_head_gt = Eigen::Isometry3d::Identity();
    bool has_gt = false;
  };

  void onInit() override {
    ros::NodeHandle& nh = getNodeHandle();
    ros::NodeHandle& pnh = getPrivateNodeHandle();
    marvis_msgs::NodeParams params(pnh);
    const std::string bags = params.get("bags", ""), phases = params.get("phases", "");
    std::istringstream b(bags), p(phases);
    for (std::string x; b >> x;) bags_.push_back(x);
    for (std::string x; p >> x;) phase_names_.push_back(x);
    phase_names_.resize(bags_.size(), "phase");
    params.read("head", head_, std::string("headsq"));
    params.read("data", data_, std::string("../shared/data"));
    params.read("out", out_, std::string("build/bench/ar_headsq.json"));
    params.read("rate", rate_, 30.0);
    params.read("start_delay", start_delay_, 3.0);
    params.read("end_wait", end_wait_, 2.0);
    params.read("model_ply", model_ply_, std::string());
    params.read("camera_frame", camera_frame_, std::string("camera_rgb_optical_frame"));
    params.read("volume_frame", volume_frame_, std::string("medical_volume"));
    params.read("perturbed_starts", perturbed_starts_, 20);
    params.read("value_offset", value_offset_, 0.0);
    params.read("presets_dir", presets_dir_, ros::package::getPath("marvis_render") + "/transfer_functions");
    params.read("registration_study", registration_study_, true);
    params.read("score_occlusion", score_occlusion_, false);
    params.read("occlusion_dump_dir", occlusion_dump_dir_, std::string());  // every 5th scored frame as PNG
    params.require(!bags_.empty(), "~bags is required (the recordings to play, one phase each)");
    params.positive("rate", rate_);
    params.atLeast("start_delay", start_delay_, 0);
    params.atLeast("end_wait", end_wait_, 0);
    params.atLeast("perturbed_starts", perturbed_starts_, 0);
    if (!params.accept(getName(), nullptr)) return;
    rgb_pub_ = nh.advertise<sensor_msgs::Image>("camera/rgb/image_raw", 5);
    rgb_info_pub_ = nh.advertise<sensor_msgs::CameraInfo>("camera/rgb/camera_info", 5);
    depth_pub_ = nh.advertise<sensor_msgs::Image>("camera/depth_registered/image_raw", 5);
    depth_info_pub_ = nh.advertise<sensor_msgs::CameraInfo>("camera/depth_registered/camera_info", 5);
    probe_pub_ = nh.advertise<sensor_msgs::Image>("probe_camera/image_raw", 5);
    probe_info_pub_ = nh.advertise<sensor_msgs::CameraInfo>("probe_camera/camera_info", 5);
    background_pub_ = nh.advertise<sensor_msgs::Image>("marvis/background/image", 1, true);
    if (score_occlusion_) {
      rect_sub_ = nh.subscribe("camera/rgb/image_rect_color", 30, &ArBenchNodelet::onRectified, this);
      mask_sub_ = nh.subscribe("marvis/augmented/occlusion_mask", 30, &ArBenchNodelet::onOcclusionMask, this);
    }
    tf_buffer_ = std::make_unique<tf2_ros::Buffer>(ros::Duration(600));
    tf_listener_ = std::make_unique<tf2_ros::TransformListener>(*tf_buffer_);
    augmented_sub_ = nh.subscribe("marvis/augmented/image_raw", 30, &ArBenchNodelet::onAugmented, this);
    // The volume's own image only before the measured (last) phase: publishing it costs the renderer.
    volume_sub_ = nh.subscribe("marvis/render/volume_image", 5, &ArBenchNodelet::onVolumeImage, this);
    timing_sub_ = nh.subscribe("marvis/timing", 200, &ArBenchNodelet::onTiming, this);
    registration_sub_ = nh.subscribe("marvis/registration/status", 5, &ArBenchNodelet::onRegistration, this);
    tracking_sub_ = nh.subscribe("marvis/tracking/status", 60, &ArBenchNodelet::onTracking, this);
    player_ = std::thread([this] { run(); });
  }

  void onAugmented(const sensor_msgs::ImageConstPtr& msg) {
    const ros::WallTime now = ros::WallTime::now();
    std::lock_guard<std::mutex> lock(mutex_);
    arrivals_.emplace(msg->header.stamp, now);
    keepRecent(recent_augmented_, msg);
    exposureCheck(msg->header.stamp);
    occlusionCheck(msg->header.stamp);
  }
  void onRectified(const sensor_msgs::ImageConstPtr& msg) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!occluder_truth_.count(msg->header.stamp)) return;
    rect_for_occlusion_[msg->header.stamp] = msg;
    occlusionCheck(msg->header.stamp);
  }
  void onOcclusionMask(const sensor_msgs::ImageConstPtr& msg) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!occluder_truth_.count(msg->header.stamp)) return;
    mask_for_occlusion_[msg->header.stamp] = msg;
    occlusionCheck(msg->header.stamp);
  }
  // Where the volume is drawn (its alpha) and the true occluder hides it: the share shown as
  // the camera image, and the IoU of the compositor's mask, there, with it. Caller holds mutex_.
  void occlusionCheck(const ros::Time& stamp) {
    const auto t = occluder_truth_.find(stamp);
    const auto r = rect_for_occlusion_.find(stamp), m = mask_for_occlusion_.find(stamp);
    const auto a = recent_augmented_.find(stamp);
    const auto vi = volume_for_occlusion_.find(stamp);
    if (t == occluder_truth_.end() || r == rect_for_occlusion_.end() || m == mask_for_occlusion_.end() ||
        a == recent_augmented_.end() || vi == volume_for_occlusion_.end())
      return;
    const sensor_msgs::Image &truth = *t->second.mask, &rect = *r->second, &mask = *m->second, &aug = *a->second;
    const sensor_msgs::Image& vol = *vi->second;
    OcclusionScore& score = occlusion_[t->second.phase];
    const std::size_t n = std::size_t(truth.width) * truth.height;
    if (vol.width == 0) {  // no volume drawn in this frame: nothing to hide
    } else if (truth.encoding == "mono8" && mask.encoding == "mono8" && rect.encoding == "rgb8" &&
               aug.encoding == "rgb8" && vol.encoding == "rgba8" && truth.data.size() == n && mask.data.size() == n &&
               rect.data.size() == 3 * n && aug.data.size() == 3 * n && vol.data.size() == 4 * n) {
      long hidden = 0, real = 0, inter = 0, uni = 0;
      // With a dump: the camera image; red: the true occluder only, green: the mask only, yellow: both.
      const bool dump = !occlusion_dump_dir_.empty() && score.frames % 5 == 0;
      cv::Mat picture;
      if (dump) picture.create(int(truth.height), int(truth.width), CV_8UC3);
      for (std::size_t p = 0; p < n; ++p) {
        const bool drawn = vol.data[4 * p + 3] != 0;  // only where the volume is drawn
        const bool masked = drawn && mask.data[p] != 0, hides = drawn && truth.data[p] != 0;
        if (dump) {
          const cv::Vec3b camera(rect.data[3 * p + 2], rect.data[3 * p + 1], rect.data[3 * p]);  // BGR
          picture.at<cv::Vec3b>(int(p / truth.width), int(p % truth.width)) =
              hides || masked ? cv::Vec3b(0, masked ? 255 : 0, hides ? 255 : 0) : camera;
        }
        if (!drawn) continue;
        bool same = true;
        for (int k = 0; k < 3; ++k) same &= std::abs(int(aug.data[3 * p + k]) - int(rect.data[3 * p + k])) <= 2;
        hidden += hides, real += hides && same, inter += hides && masked, uni += hides || masked;
      }
      if (dump && hidden >= 300) {
        char name[64];
        std::snprintf(name, sizeof name, "/occlusion_%d_%03d.png", t->second.phase, score.frames);
        cv::imwrite(occlusion_dump_dir_ + name, picture);
      }
      if (hidden >= 300) {
        ++score.frames;
        score.hidden_px += hidden, score.real_px += real, score.inter_px += inter, score.union_px += uni;
        score.frame_real_share.push_back(double(real) / hidden);
      }
    } else {
      ++score.skipped;
    }
    occluder_truth_.erase(t);
    rect_for_occlusion_.erase(r);
    mask_for_occlusion_.erase(m);
    volume_for_occlusion_.erase(vi);
  }
  void onVolumeImage(const sensor_msgs::ImageConstPtr& msg) {
    std::lock_guard<std::mutex> lock(mutex_);
    keepRecent(recent_volume_, msg);
    exposureCheck(msg->header.stamp);
    if (occluder_truth_.count(msg->header.stamp)) {
      volume_for_occlusion_[msg->header.stamp] = msg;
      occlusionCheck(msg->header.stamp);
    }
  }
  static void keepRecent(std::map<ros::Time, sensor_msgs::ImageConstPtr>& m, const sensor_msgs::ImageConstPtr& msg) {
    m[msg->header.stamp] = msg;
    while (m.size() > 15) m.erase(m.begin());
  }
  // Where the volume is opaque, how bright the augmented image is against the camera image
  // (mean linear luminance, gamma 2.2): 1 when the render is exposed like the camera. Caller
  // holds mutex_.
  void exposureCheck(const ros::Time& stamp) {
    const auto c = recent_colour_.find(stamp), a = recent_augmented_.find(stamp), v = recent_volume_.find(stamp);
    if (c == recent_colour_.end() || a == recent_augmented_.end() || v == recent_volume_.end()) return;
    const sensor_msgs::Image &colour = *c->second, &augmented = *a->second, &volume = *v->second;
    if (colour.encoding != "rgb8" || augmented.encoding != "rgb8" || volume.encoding != "rgba8" ||
        colour.data.size() != augmented.data.size() || volume.data.size() != colour.data.size() / 3 * 4)
      return;
    double lum_camera = 0, lum_augmented = 0;
    int n = 0;
    auto linear = [](std::uint8_t x) { return std::pow(x / 255.0, 2.2); };
    for (std::size_t p = 0; p < colour.data.size() / 3; p += 3) {
      if (volume.data[4 * p + 3] < 230) continue;
      double lc = 0, la = 0;
      for (int k = 0; k < 3; ++k) {
        const double w = k == 0 ? 0.2126 : k == 1 ? 0.7152 : 0.0722;
        lc += w * linear(colour.data[3 * p + k]);
        la += w * linear(augmented.data[3 * p + k]);
      }
      lum_camera += lc, lum_augmented += la, ++n;
    }
    if (n > 200 && lum_camera > 0) exposure_ratios_.push_back(lum_augmented / lum_camera);
    recent_volume_.erase(v);
  }
  void onTiming(const marvis_msgs::StageTimingConstPtr& t) {
    std::lock_guard<std::mutex> lock(mutex_);
    timings_[t->stage][t->header.stamp] = t->ms;
    starts_[t->stage][t->header.stamp] = t->started.toSec();
  }
  void onTracking(const marvis_msgs::TrackingStatusConstPtr& s) {
    std::lock_guard<std::mutex> lock(mutex_);
    tracking_[s->header.stamp] = s;
  }
  void onRegistration(const marvis_msgs::RegistrationStatusConstPtr& s) {
    std::lock_guard<std::mutex> lock(mutex_);
    registration_ = s;
  }

  // --- the sensor ----------------------------------------------------------------------------------

  void run() {
    std::this_thread::sleep_for(std::chrono::duration<double>(start_delay_));  // subscribers connect
    try {
      for (std::size_t i = 0; i < bags_.size() && !stop_; ++i) play(int(i));
      const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(end_wait_);
      while (!stop_ && std::chrono::steady_clock::now() < until)
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      if (!stop_) score();
    } catch (const std::exception& e) {
      NODELET_FATAL("ar_bench: %s", e.what());
    }
    ros::requestShutdown();
  }

  void play(int phase) {
    rosbag::Bag bag(bags_[std::size_t(phase)], rosbag::bagmode::Read);
    // The camera's static frames (as depth_capture publishes them); never the truth.
    {
      rosbag::View statics(bag, rosbag::TopicQuery(std::vector<std::string>{"/tf_static"}));
      std::vector<geometry_msgs::TransformStamped> keep;
      for (const auto& m : statics)
        if (auto tf = m.instantiate<tf2_msgs::TFMessage>())
          for (const auto& t : tf->transforms) {
            if (isGroundTruth(t.header.frame_id) || isGroundTruth(t.child_frame_id)) {
              if (t.child_frame_id == "medical_volume_gt") head_gt_from_volume_gt_ = tf2::transformToEigen(t);
              continue;
            }
            keep.push_back(t);
            keep.back().header.stamp = ros::Time::now();
          }
      static_broadcaster_.sendTransform(keep);
    }
    std::map<ros::Time, Eigen::Isometry3d> truth;
    {
      rosbag::View poses(bag, rosbag::TopicQuery(std::vector<std::string>{"/marvis/ground_truth/head_pose"}));
      for (const auto& m : poses)
        if (auto p = m.instantiate<geometry_msgs::PoseStamped>()) {
          Eigen::Isometry3d x;
          tf2::fromMsg(p->pose, x);
          truth[p->header.stamp] = x;
        }
    }
    {  // the room before the patient sat down: what BackgroundCapture would publish
      rosbag::View bgs(bag, rosbag::TopicQuery(std::vector<std::string>{"/marvis/background/image"}));
      for (const auto& m : bgs)
        if (auto bg = m.instantiate<sensor_msgs::Image>()) {
          bg->header.stamp = ros::Time::now();
          background_pub_.publish(bg);
        }
    }
    std::map<ros::Time, sensor_msgs::ImageConstPtr> occluders;  // scoring only, by the colour's stamp
    if (score_occlusion_) {
      rosbag::View masks(bag, rosbag::TopicQuery(std::vector<std::string>{"/marvis/ground_truth/occluder_mask"}));
      for (const auto& m : masks)
        if (auto mask = m.instantiate<sensor_msgs::Image>()) occluders[mask->header.stamp] = mask;
    }
    const std::vector<std::string> topics{"/camera/rgb/image_raw",
                                          "/camera/rgb/camera_info",
                                          "/camera/depth_registered/image_raw",
                                          "/camera/depth_registered/camera_info",
                                          "/probe_camera/image_raw",
                                          "/probe_camera/camera_info"};
    // A reader thread decodes the bag ahead, at the lowest CPU priority: decompressing three
    // images per frame is the benchmark's work, not the sensor's, and must not delay the chain.
    struct Message {
      int topic;
      sensor_msgs::ImagePtr image;
      sensor_msgs::CameraInfoPtr info;
    };
    struct Frame {
      ros::Time recorded;
      std::vector<Message> messages;
    };
    std::deque<Frame> ready;
    std::mutex ready_mutex;
    std::condition_variable ready_cv;
    bool done = false;
    std::thread reader([&] {
      setpriority(PRIO_PROCESS, pid_t(syscall(SYS_gettid)), 19);
      rosbag::View view(bag, rosbag::TopicQuery(topics));
      Frame frame;
      auto push = [&] {
        if (frame.messages.empty()) return;
        std::unique_lock<std::mutex> lock(ready_mutex);
        while (!ready_cv.wait_for(lock, std::chrono::milliseconds(100), [&] { return ready.size() < 20 || stop_; })) {
        }
        ready.push_back(std::move(frame));
        frame = Frame();
        ready_cv.notify_all();
      };
      for (const auto& m : view) {
        if (stop_) break;
        Message msg;
        msg.topic = int(std::find(topics.begin(), topics.end(), m.getTopic()) - topics.begin());
        ros::Time stamp;
        if (msg.topic % 2 == 0) {
          if (!(msg.image = m.instantiate<sensor_msgs::Image>())) continue;
          stamp = msg.image->header.stamp;
        } else {
          if (!(msg.info = m.instantiate<sensor_msgs::CameraInfo>())) continue;
          stamp = msg.info->header.stamp;
        }
        // One frame: the messages of one stamp, and the colour captured up to 17 ms from the
        // depth (--realism real: 12 ms after it), as BagFrameReader pairs them. All are
        // published with one new stamp; the offset stays in the images' content.
        const bool taken = std::any_of(frame.messages.begin(), frame.messages.end(),
                                       [&](const Message& x) { return x.topic == msg.topic; });
        if (frame.messages.empty() || taken || std::abs((stamp - frame.recorded).toSec()) > 0.017) {
          push();
          frame.recorded = stamp;
        }
        if (msg.topic == 2) frame.recorded = stamp;  // the ground truth is at the depth's stamp
        frame.messages.push_back(msg);
      }
      push();
      std::lock_guard<std::mutex> lock(ready_mutex);
      done = true;
      ready_cv.notify_all();
    });
    {  // half a second read ahead before the clock starts
      std::unique_lock<std::mutex> lock(ready_mutex);
      ready_cv.wait(lock, [&] { return ready.size() >= 15 || done; });
    }
    ros::Publisher* publishers[6] = {&rgb_pub_,        &rgb_info_pub_, &depth_pub_,
                                     &depth_info_pub_, &probe_pub_,    &probe_info_pub_};
    // The measured phase: no extra image (unless occlusion is scored: where the volume is drawn).
    if (phase + 1 == int(bags_.size()) && !score_occlusion_) volume_sub_.shutdown();
    const auto start = std::chrono::steady_clock::now();
    int frame = 0, late = 0;
    while (!stop_) {
      Frame f;
      {
        std::unique_lock<std::mutex> lock(ready_mutex);
        if (ready.empty() && !done) ++late;  // the reader fell behind
        ready_cv.wait(lock, [&] { return !ready.empty() || done; });
        if (ready.empty()) break;
        f = std::move(ready.front());
        ready.pop_front();
        ready_cv.notify_all();
      }
      const auto frame_start = start + std::chrono::duration<double>(frame / rate_);
      std::this_thread::sleep_until(frame_start);
      const ros::Time now = ros::Time::now();
      InputFrame in;
      in.phase = phase;
      in.stamp = in.depth_stamp = now;
      const auto gt = truth.find(f.recorded);
      in.has_gt = gt != truth.end();
      if (in.has_gt) in.camera_from_head_gt = gt->second;
      // As a driver delivers them: the depth frame (and the probe) now, the colour image when
      // it was exposed, as long after the depth as in the recording (12 ms), with that stamp.
      double colour_offset = 0;
      for (const Message& m : f.messages)
        if (m.topic == 0 && m.image)
          colour_offset = std::clamp((m.image->header.stamp - f.recorded).toSec(), 0.0, 0.5 / rate_);
      bool colour = false;
      for (int pass = 0; pass < 2; ++pass) {
        const bool colour_pass = pass == 1;
        if (colour_pass && colour_offset > 0) {
          std::this_thread::sleep_until(frame_start + std::chrono::duration<double>(colour_offset));
          in.stamp = now + ros::Duration(colour_offset);
        }
        for (const Message& m : f.messages) {
          if ((m.topic < 2) != colour_pass) continue;
          const ros::Time stamp = m.topic < 2 ? in.stamp : now;
          if (m.image) {
            if (m.topic == 0 && !occluders.empty()) {
              const auto o = occluders.find(m.image->header.stamp);
              if (o != occluders.end()) {
                std::lock_guard<std::mutex> lock(mutex_);
                occluder_truth_[stamp] = {o->second, phase};
              }
            }
            m.image->header.stamp = stamp;
            publishers[m.topic]->publish(m.image);
            colour |= m.topic == 0;
            if (m.topic == 0 && phase + 1 < int(bags_.size())) {
              std::lock_guard<std::mutex> lock(mutex_);
              keepRecent(recent_colour_, m.image);
            }
          } else {
            m.info->header.stamp = stamp;
            publishers[m.topic]->publish(m.info);
          }
        }
      }
      if (colour) {
        std::lock_guard<std::mutex> lock(mutex_);
        inputs_.push_back(in);
      }
      ++frame;
    }
    ready_cv.notify_all();
    reader.join();
    if (late > 0) NODELET_WARN("ar_bench: the bag reader fell behind %d times", late);
    phase_wall_.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    NODELET_INFO("ar_bench: %s: %d frames replayed in %.1f s", bags_[std::size_t(phase)].c_str(), frame,
                 phase_wall_.back());
    late_frames_ += late;
    if (phase + 1 == int(bags_.size())) live_end_cpu_ = processCpuSeconds(), live_end_wall_ = ros::WallTime::now();
    if (phase + 2 == int(bags_.size())) live_start_cpu_ = processCpuSeconds(), live_start_wall_ = ros::WallTime::now();
  }

  // --- scoring --------------------------------------------------------------------------------------

  void score() {
    std::lock_guard<std::mutex> lock(mutex_);
    const HeadPreset* preset = findHeadPreset(head_);
    if (!preset) throw std::runtime_error("unknown head " + head_);
    marvis_render::Volume volume = marvis_render::readVolume(data_ + "/volumes/" + preset->file);
    HeadModel head(volume, preset->iso, preset->anatomy);
    // The scorer's own skin: forward-facing first hits of the true iso-surface, volume frame.
    std::vector<Eigen::Vector3d> skin;
    for (const auto& p : frontSkinPoints(head, volume, 3000)) skin.push_back(head.headFromVolume().inverse() * p);

    std::ostringstream js;
    js << "{\n  \"head\": \"" << head_ << "\",\n  \"phases\": {\n";
    Summary live;
    for (std::size_t ph = 0; ph < bags_.size(); ++ph) {
      const Summary s = scorePhase(int(ph), skin);
      if (ph + 1 == bags_.size()) live = s;
      js << "    \"" << phase_names_[ph] << "\": " << s.json << (ph + 1 < bags_.size() ? ",\n" : "\n");
    }
    js << "  },\n";
    const double wall = (live_end_wall_ - live_start_wall_).toSec();
    js << "  \"process\": {\"cpu_cores_live\": " << json(wall > 0 ? (live_end_cpu_ - live_start_cpu_) / wall : NAN)
       << ", \"reader_fell_behind\": " << late_frames_
       << ", \"rss_includes\": \"the benchmark's bag reader, up to 20 decoded frames ahead (about 50 MB)\""
       << ", \"rss_mb\": " << json(statusMb("VmRSS")) << ", \"rss_peak_mb\": " << json(statusMb("VmHWM")) << "},\n";
    const RegistrationStudy reg = registration_study_ ? registrationStudy(volume, *preset, skin) : RegistrationStudy{};
    js << "  \"registration\": " << reg.json << ",\n";
    const Quantiles ex = quantilesOf(exposure_ratios_);
    js << "  \"exposure\": {\"augmented_over_camera_luminance\": {\"median\": " << json(ex.p50)
       << ", \"frames\": " << ex.count
       << "}, \"where\": \"pixels where the volume is opaque, scan phase after registration\"},\n";
    js << "  \"summary\": {\"ar_fps\": " << json(live.fps) << ", \"latency_ms_p95\": " << json(live.latency_p95)
       << ", \"dropped_ratio\": " << json(live.dropped) << ", \"overlay_rms_mm\": " << json(live.overlay_rms)
       << ", \"overlay_coarse_rms_mm\": " << json(live.overlay_coarse_rms)
       << ", \"registration_success_ratio\": " << json(reg.success_ratio) << ", \"registration_s\": " << json(reg.max_s)
       << ", \"compositing_ms_median\": " << json(live.compositing_ms)
       << ", \"occlusion_iou\": " << json(live.occlusion_iou) << "}\n}\n";
    std::ofstream(out_) << js.str();
    NODELET_INFO(
        "ar_bench: wrote %s: %.1f augmented images/s, latency p95 %.1f ms, %.2f %% dropped, overlay %.2f mm "
        "(coarse %.2f mm), registration %.0f %% from perturbed starts, %.2f s",
        out_.c_str(), live.fps, live.latency_p95, 100 * live.dropped, live.overlay_rms, live.overlay_coarse_rms,
        100 * reg.success_ratio, reg.max_s);
  }

  struct OcclusionScore {
    int frames = 0, skipped = 0;
    long hidden_px = 0, real_px = 0, inter_px = 0, union_px = 0;
    std::vector<double> frame_real_share;
  };
  struct OccluderTruth {
    sensor_msgs::ImageConstPtr mask;
    int phase = 0;
  };

  struct Summary {
    double fps = 0, latency_p95 = 0, dropped = 0, overlay_rms = NAN, overlay_coarse_rms = NAN, occlusion_iou = NAN,
           compositing_ms = NAN;
    std::string json;
  };

  // A stage's entry for an input frame: under the colour image's stamp (rendering,
  // compositing) or the depth frame's (segmentation, tracking).
  template <class Map>
  static typename Map::const_iterator findFor(const Map& m, const InputFrame& f) {
    const auto it = m.find(f.stamp);
    return it != m.end() ? it : m.find(f.depth_stamp);
  }

  // Caller holds mutex_.
  Summary scorePhase(int phase, const std::vector<Eigen::Vector3d>& skin) {
    std::vector<InputFrame> in;
    for (const auto& f : inputs_)
      if (f.phase == phase) in.push_back(f);
    Summary s;
    if (in.empty()) {
      s.json = "{}";
      return s;
    }
    const auto& rendered = timings_["rendering"];
    std::vector<double> latency, overlay, overlay_coarse;
    int delivered = 0, augmented = 0;
    Eigen::Affine3d fine_inv = Eigen::Affine3d::Identity(), coarse = Eigen::Affine3d::Identity();
    const bool have_reg = bool(registration_);
    if (have_reg) {
      fine_inv = affineOf(registration_->transform, unitScale()).inverse();  // the rigid part, on tf
      coarse = affineOf(registration_->coarse_transform, registration_->coarse_scale);
    }
    Eigen::Affine3d fine_scale = Eigen::Affine3d::Identity();  // a generic volume's scale (not on tf)
    if (have_reg)
      fine_scale.linear() =
          Eigen::Vector3d(registration_->scale.x, registration_->scale.y, registration_->scale.z).asDiagonal();
    views_.clear();
    for (const InputFrame& f : in) {
      const auto a = arrivals_.find(f.stamp);
      if (a == arrivals_.end()) continue;
      ++delivered;
      latency.push_back(1e3 * (a->second.toSec() - f.stamp.toSec()));
      if (!rendered.count(f.stamp)) continue;  // passed on without the volume
      ++augmented;
      if (!f.has_gt || !have_reg) continue;
      Eigen::Isometry3d camera_from_volume_tf;
      try {
        // The chain's placement for the depth frame, against the truth at its instant.
        camera_from_volume_tf =
            tf2::transformToEigen(tf_buffer_->lookupTransform(camera_frame_, volume_frame_, f.depth_stamp));
      } catch (const tf2::TransformException&) {
        continue;
      }
      const Eigen::Isometry3d gt = f.camera_from_head_gt * head_gt_from_volume_gt_;
      const Eigen::Affine3d est = camera_from_volume_tf * fine_scale;
      overlay.push_back(placementRmsMm(skin, est, gt));
      // The same frame with the coarse placement: camera_from_model * coarse.
      const Eigen::Isometry3d camera_from_model((camera_from_volume_tf * fine_inv).matrix());
      overlay_coarse.push_back(placementRmsMm(skin, camera_from_model * coarse, gt));
      views_.push_back({camera_from_model, gt});
    }
    const double seconds = in.size() / rate_;
    s.fps = delivered / seconds;
    s.dropped = 1.0 - double(delivered) / double(in.size());
    const Quantiles lq = quantilesOf(latency);
    s.latency_p95 = lq.p95;
    if (!overlay.empty()) s.overlay_rms = rmsOf(overlay), s.overlay_coarse_rms = rmsOf(overlay_coarse);
    std::ostringstream j;
    j << "{\"frames_in\": " << in.size() << ", \"frames_out\": " << delivered
      << ", \"frames_with_volume\": " << augmented << ", \"fps\": " << json(s.fps)
      << ", \"volume_fps\": " << json(augmented / seconds) << ", \"dropped_ratio\": " << json(s.dropped)
      << ", \"latency_ms\": {\"p50\": " << json(lq.p50) << ", \"p95\": " << json(lq.p95)
      << ", \"max\": " << json(lq.max) << "}, \"stage_ms\": {";
    bool first = true;
    for (const auto& [stage, per_frame] : timings_) {
      std::vector<double> v;
      for (const InputFrame& f : in) {
        const auto t = findFor(per_frame, f);
        if (t != per_frame.end()) v.push_back(t->second);
      }
      if (v.empty()) continue;
      const Quantiles q = quantilesOf(v);
      if (stage == "compositing") s.compositing_ms = q.p50;
      j << (first ? "" : ", ") << "\"" << stage << "\": {\"median\": " << json(q.p50) << ", \"p95\": " << json(q.p95)
        << ", \"frames\": " << q.count << "}";
      first = false;
    }
    {  // what the tracker reported for the phase's frames
      int recovered = 0, lost = 0, reconstructing = 0;
      std::vector<double> recovery;
      for (const InputFrame& f : in) {
        const auto t = tracking_.find(f.depth_stamp);
        if (t == tracking_.end()) continue;
        recovered += t->second->state == marvis_msgs::TrackingStatus::RECOVERED;
        lost += t->second->state == marvis_msgs::TrackingStatus::LOST;
        reconstructing += t->second->state == marvis_msgs::TrackingStatus::RECONSTRUCTING;
        if (t->second->recovery_ms > 0) recovery.push_back(t->second->recovery_ms);
      }
      j << "}, \"tracker\": {\"reconstructing\": " << reconstructing << ", \"recovered\": " << recovered
        << ", \"lost\": " << lost << ", \"recovery_ms_max\": " << json(quantilesOf(recovery).max);
    }
    j << "}, \"waits_ms\": {";
    // Where a frame waits: before each stage starts, after the previous one ended.
    const char* chain[] = {"segmentation", "tracking", "rendering", "compositing"};
    for (int k = 0; k <= 4; ++k) {
      std::vector<double> v;
      for (const InputFrame& f : in) {
        double ready = f.stamp.toSec(), begin = NAN;
        if (k > 0) {
          const auto& st = starts_[chain[k - 1]];
          const auto a = findFor(st, f);
          if (a == st.end()) continue;
          ready = a->second + findFor(timings_[chain[k - 1]], f)->second / 1e3;
        }
        if (k < 4) {
          const auto& st = starts_[chain[k]];
          const auto b = findFor(st, f);
          if (b == st.end()) continue;
          begin = b->second;
        } else {
          const auto b = arrivals_.find(f.stamp);
          if (b == arrivals_.end()) continue;
          begin = b->second.toSec();
        }
        v.push_back(1e3 * (begin - ready));
      }
      const Quantiles q = quantilesOf(v);
      j << (k ? ", " : "") << "\"" << (k < 4 ? std::string("before_") + chain[k] : std::string("after_compositing"))
        << "\": {\"median\": " << json(q.p50) << ", \"p95\": " << json(q.p95) << "}";
    }
    j << "}";
    if (occlusion_.count(phase)) {
      const OcclusionScore& o = occlusion_[phase];
      s.occlusion_iou = o.union_px > 0 ? double(o.inter_px) / o.union_px : NAN;
      j << ", \"occlusion\": {\"frames\": " << o.frames << ", \"iou\": " << json(s.occlusion_iou)
        << ", \"real_share\": " << json(o.hidden_px > 0 ? double(o.real_px) / o.hidden_px : NAN)
        << ", \"volume_share\": " << json(o.hidden_px > 0 ? 1.0 - double(o.real_px) / o.hidden_px : NAN)
        << ", \"real_share_worst_frame\": "
        << json(o.frame_real_share.empty() ? NAN
                                           : *std::min_element(o.frame_real_share.begin(), o.frame_real_share.end()))
        << ", \"skipped\": " << o.skipped
        << ", \"where\": \"where the volume is drawn: the true occluder's pixels (real_share: shown as the camera "
           "image) and the IoU of the compositor's occlusion mask with them\"}";
    }
    if (!overlay.empty())
      j << ", \"overlay_rms_mm\": " << json(s.overlay_rms)
        << ", \"overlay_frame_mm\": {\"median\": " << json(quantilesOf(overlay).p50)
        << ", \"max\": " << json(quantilesOf(overlay).max)
        << "}, \"overlay_coarse_rms_mm\": " << json(s.overlay_coarse_rms) << ", \"overlay_frames\": " << overlay.size();
    j << "}";
    s.json = j.str();
    return s;
  }

  struct RegistrationStudy {
    double success_ratio = NAN, max_s = NAN;
    std::string json = "{}";
  };

  // The registration alone, on the tracker's saved model. Caller holds mutex_.
  RegistrationStudy registrationStudy(marvis_render::Volume volume, const HeadPreset& preset,
                                      const std::vector<Eigen::Vector3d>& skin) {
    RegistrationStudy r;
    if (model_ply_.empty() || !registration_) return r;
    const marvis_tracking::TriangleMesh mesh = marvis_tracking::readPly(model_ply_);
    marvis_render::OrientedPoints model;
    model.points = mesh.vertices;
    model.normals = mesh.normals;
    // The placement the truth implies for this model: over the live frames (the last phase
    // scored), the tracked model frame against the true volume pose (tracking error averages out).
    std::vector<Eigen::Isometry3d> implied;
    for (const ModelView& v : views_) implied.push_back(v.camera_from_model.inverse() * v.camera_from_volume_gt);
    if (implied.empty()) return r;
    const Eigen::Isometry3d reference = meanPose(implied);
    // The registration as the node runs it.
    const auto t0 = std::chrono::steady_clock::now();
    for (float& v : volume.data) v += float(value_offset_);
    marvis_render::SkinSurfaceParams sp;
    sp.iso_value = marvis_render::presetIsoValue(presets_dir_, "", volume);
    sp.min_spacing_mm = 1.0f;
    marvis_render::SkinRegistration reg(marvis_render::extractSkinSurface(volume, sp));
    const double prepare_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    marvis_render::CoarseParams cp;
    cp.anatomy.anterior = marvis_render::axisFromName(preset.anatomy.anterior);
    cp.anatomy.superior = marvis_render::axisFromName(preset.anatomy.superior);
    const auto t1 = std::chrono::steady_clock::now();
    const marvis_render::Placement coarse = marvis_render::coarseRegistration(model, reg.skin(), cp);
    const marvis_render::RegistrationResult fine = reg.refine(model, coarse, marvis_render::FineParams());
    const double auto_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
    const Eigen::Affine3d ref(reference.matrix());
    const double coarse_mm = placementRmsMm(skin, coarse.matrix(), ref),
                 fine_mm = placementRmsMm(skin, fine.placement.matrix(), ref);
    // From perturbed starts: the coarse placement turned 30 deg about a random axis through the
    // model's centre and moved 30 mm in a random direction.
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    for (const auto& p : model.points) centre += p.cast<double>();
    centre /= double(model.size());
    std::mt19937 rng(12345);
    std::normal_distribution<double> g(0, 1);
    int ok = 0;
    std::vector<double> seconds{auto_s}, errors;
    for (int k = 0; k < perturbed_starts_; ++k) {
      const Eigen::Vector3d axis(g(rng), g(rng), g(rng)), dir(g(rng), g(rng), g(rng));
      const Eigen::Isometry3d p = perturbation(axis, 30.0, centre, 0.03 * dir.normalized());
      marvis_render::Placement start = coarse;
      start.rotation = p.linear() * coarse.rotation;
      start.translation = p * coarse.translation;
      const auto s0 = std::chrono::steady_clock::now();
      const marvis_render::RegistrationResult out = reg.refine(model, start, marvis_render::FineParams());
      seconds.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - s0).count());
      const double same = placementRmsMm(skin, out.placement.matrix(), fine.placement.matrix());
      errors.push_back(placementRmsMm(skin, out.placement.matrix(), ref));
      ok += out.converged && same <= 1.0;
    }
    r.success_ratio = perturbed_starts_ > 0 ? double(ok) / perturbed_starts_ : NAN;
    r.max_s = std::max(quantilesOf(seconds).max, double(registration_->registration_ms) / 1000);
    std::ostringstream j;
    j << "{\"model_points\": " << model.size() << ", \"skin_points\": " << reg.skin().size()
      << ", \"prepare_s\": " << json(prepare_s) << ", \"coarse_error_mm\": " << json(coarse_mm)
      << ", \"fine_error_mm\": " << json(fine_mm) << ", \"fine_converged\": " << (fine.converged ? "true" : "false")
      << ", \"fine_rms_mm\": " << json(fine.rms_mm) << ", \"fine_inlier_ratio\": " << json(fine.inlier_ratio)
      << ", \"in_graph_ms\": " << json(registration_->registration_ms) << ", \"automatic_s\": " << json(auto_s)
      << ", \"perturbed_starts\": " << perturbed_starts_ << ", \"perturbation\": \"30 deg, 30 mm\""
      << ", \"perturbed_success_ratio\": " << json(r.success_ratio)
      << ", \"perturbed_error_mm\": {\"median\": " << json(quantilesOf(errors).p50)
      << ", \"max\": " << json(quantilesOf(errors).max)
      << "}, \"seconds\": {\"median\": " << json(quantilesOf(seconds).p50)
      << ", \"max\": " << json(quantilesOf(seconds).max)
      << "}, \"reference\": \"the mean over live frames of the tracked model frame against the true volume pose\"}";
    r.json = j.str();
    return r;
  }

  std::vector<std::string> bags_, phase_names_;
  std::string head_, data_, out_, model_ply_, camera_frame_, volume_frame_, presets_dir_;
  double rate_ = 30, start_delay_ = 3, end_wait_ = 2, value_offset_ = 0;
  int perturbed_starts_ = 20;
  std::atomic<bool> stop_{false};
  int late_frames_ = 0;
  std::thread player_;

  std::mutex mutex_;
  std::vector<InputFrame> inputs_;
  // The scored phase's frames with the volume: the tracked model frame and the true volume pose.
  struct ModelView {
    Eigen::Isometry3d camera_from_model, camera_from_volume_gt;
  };
  std::vector<ModelView> views_;
  std::map<ros::Time, ros::WallTime> arrivals_;
  std::map<std::string, std::map<ros::Time, double>> timings_, starts_;
  marvis_msgs::RegistrationStatusConstPtr registration_;
  Eigen::Isometry3d head_gt_from_volume_gt_ = Eigen::Isometry3d::Identity();
  std::vector<double> phase_wall_;
  double live_start_cpu_ = 0, live_end_cpu_ = 0;
  ros::WallTime live_start_wall_, live_end_wall_;

  ros::Publisher rgb_pub_, rgb_info_pub_, depth_pub_, depth_info_pub_, probe_pub_, probe_info_pub_;
  ros::Subscriber augmented_sub_, timing_sub_, registration_sub_, tracking_sub_, volume_sub_;
  std::map<ros::Time, sensor_msgs::ImageConstPtr> recent_colour_, recent_augmented_, recent_volume_;
  std::map<ros::Time, OccluderTruth> occluder_truth_;  // scoring only: by the published stamp
  std::map<ros::Time, sensor_msgs::ImageConstPtr> rect_for_occlusion_, mask_for_occlusion_, volume_for_occlusion_;
  std::map<int, OcclusionScore> occlusion_;
  bool registration_study_ = true, score_occlusion_ = false;
  std::string occlusion_dump_dir_;
  ros::Publisher background_pub_;
  ros::Subscriber rect_sub_, mask_sub_;
  std::vector<double> exposure_ratios_;
  std::map<ros::Time, marvis_msgs::TrackingStatusConstPtr> tracking_;
  std::unique_ptr<tf2_ros::Buffer> tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;
  tf2_ros::StaticTransformBroadcaster static_broadcaster_;
};

}  // namespace marvis_sim

PLUGINLIB_EXPORT_CLASS(marvis_sim::ArBenchNodelet, nodelet::Nodelet)
