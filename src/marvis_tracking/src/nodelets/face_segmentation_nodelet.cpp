// FaceSegmentation: Viola-Jones on the colour image, the face mapped to the registered
// depth, the depth restricted to the head while the tracker reconstructs, background cut
// and bilateral filter every frame (the work lives in FaceSegmenter).
//
// Subscribes rgb/image_rect_color and depth_registered/image_rect (16UC1 mm or 32FC1 m),
// both rectified (marvis_tracking/Rectify: the camera is P's pinhole) and paired by stamp
// (the nearest within ~max_stamp_gap, as soon as both are in; while the tracker holds the head,
// a depth frame whose colour image would not be searched is segmented alone, at once: the colour
// camera exposes ~12 ms after it), depth_registered/camera_info
// (latest), marvis/tracking/status (to know when reconstruction ends) and
// marvis/tracking/head_roi (while the tracker holds the head, only the depth there is kept).
// Publishes marvis/segmentation/depth (32FC1 m) with marvis/segmentation/camera_info (the
// rectified camera: K = P, no distortion), the same depth before the filter on
// marvis/segmentation/depth_unfiltered (the tracker fuses it), marvis/segmentation/face_roi
// (RegionOfInterest, depth pixels) and marvis/segmentation/cloud (PointCloud2, throttled).
//
// Without a face the head can still be seeded (FaceSegmenter): by a point the user clicks in
// rviz ("Publish Point" on /clicked_point, geometry_msgs/PointStamped, any frame tf knows) or
// gives as ~roi [x, y, width, height] in depth pixels (its centre), or, after
// ~blob_after_frames frames without a face, by the nearest head-sized depth blob. Which
// source placed the head is logged whenever it changes.
#include <algorithm>
#include <deque>
#include <vector>
#include <marvis_msgs/image_msg.h>
#include <marvis_msgs/lazy_inputs.h>
#include <marvis_msgs/node_params.h>

#include "ros_params.h"
#include <marvis_msgs/camera_info.h>
#include <marvis_msgs/depth_image.h>
#include <marvis_msgs/frame_memory.h>
#include <marvis_tracking/FaceSegmentationConfig.h>
#include <dynamic_reconfigure/server.h>
#include <marvis_msgs/stage_diagnostics.h>
#include <cv_bridge/cv_bridge.h>
#include <image_transport/image_transport.h>
#include <nodelet/nodelet.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/PointCloud2.h>
#include <sensor_msgs/RegionOfInterest.h>
#include <sensor_msgs/image_encodings.h>
#include <sensor_msgs/point_cloud2_iterator.h>
#include <geometry_msgs/PointStamped.h>
#include <tf2_eigen/tf2_eigen.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include <marvis_msgs/stage_timing.h>
#include <marvis_msgs/TrackingStatus.h>

#include <atomic>
#include <condition_variable>
#include <optional>
#include <set>
#include <thread>
#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <pluginlib/class_list_macros.hpp>

#include "marvis_tracking/face_segmentation.hpp"
#include "marvis_tracking/frame_pairer.hpp"

namespace marvis_tracking {

namespace enc = sensor_msgs::image_encodings;

class FaceSegmentationNodelet : public nodelet::Nodelet {
 public:
  ~FaceSegmentationNodelet() override {
    {
      std::lock_guard<std::mutex> lock(work_mutex_);
      stopping_ = true;
    }
    work_cv_.notify_all();
    if (worker_.joinable()) worker_.join();
  }

 private:
  void onInit() override {
    marvis_msgs::keepFreedMemoryForReuse();
    ros::NodeHandle& nh = getNodeHandle();
    ros::NodeHandle& pnh = getPrivateNodeHandle();
    // The first stage after the camera: it notices when the camera falls silent.
    marvis_msgs::StageDiagnosticsLimits limits = marvis_msgs::StageDiagnosticsLimits::videoStage();
    limits.silence_s = 1.0;
    diagnostics_ = std::make_unique<marvis_msgs::StageDiagnostics>(nh, pnh, getName(), "segmentation", limits);
    marvis_msgs::NodeParams params(pnh);
    const FaceSegmentationParams p = readFaceSegmentationParams(params);
    restrict_during_reconstruction_ = params.get("restrict_during_reconstruction", true);
    cloud_every_ = params.get("cloud_every", 5);
    // While the tracker holds the head the face box is only a hint for relocalisation:
    // detecting it in every n-th frame saves most of the detector's time.
    detect_every_tracking_ = params.get("detect_every_while_tracking", 1);
    const std::vector<int> roi = params.get("roi", std::vector<int>());
    const std::string clicked_topic = params.get("clicked_point_topic", "/clicked_point");
    // A Kinect (and the realistic recordings) captures colour up to 16 ms after depth: exact
    // pairing would drop every frame, and message_filters' approximate policy waits for the
    // next frame to be sure of a match (33 ms more latency). The pairer hands a pair on as soon
    // as its second image is in.
    const double gap_s = params.get("max_stamp_gap", 0.017);
    params.atLeast("cloud_every", cloud_every_.load(), 0);
    params.atLeast("detect_every_while_tracking", detect_every_tracking_.load(), 1);
    params.require(gap_s >= 0 && gap_s < 1,
                   "~max_stamp_gap must lie in [0, 1) s, not " + marvis_msgs::NodeParams::number(gap_s));
    params.require(roi.empty() || (roi.size() == 4 && roi[2] > 0 && roi[3] > 0),
                   "~roi must be [x, y, width, height] in depth pixels");
    if (params.ok()) params.check([&] { segmenter_ = std::make_unique<FaceSegmenter>(p); });  // e.g. no cascade file
    if (!params.accept(getName(), diagnostics_.get())) return;
    // The parameters that may change while running (cfg/FaceSegmentation.cfg; the values just
    // read are on the parameter server, so the first callback applies them again).
    reconfigure_ = std::make_unique<dynamic_reconfigure::Server<FaceSegmentationConfig>>(config_mutex_, pnh);
    reconfigure_->setCallback([this](FaceSegmentationConfig& c, uint32_t) { onReconfigure(c); });
    NODELET_INFO(
        "face_segmentation: cascade %s (+%zu fallback stages), Z cut %.2f m, bilateral %dx%d sigma_d %.1f px "
        "sigma_c %.0f mm, depth blob after %d frames without a face",
        p.detector.cascade_path.c_str(), p.detector.fallbacks.size(), p.z_max, 2 * p.bilateral.radius + 1,
        2 * p.bilateral.radius + 1, p.bilateral.sigma_d, p.bilateral.sigma_c * 1000, p.blob_after_frames);
    if (!roi.empty()) {
      segmenter_->setUserPoint(cv::Point2f(roi[0] + roi[2] / 2.f, roi[1] + roi[3] / 2.f));
      NODELET_INFO("face_segmentation: head seeded by the user point at the centre of ~roi (%.0f, %.0f)",
                   roi[0] + roi[2] / 2.f, roi[1] + roi[3] / 2.f);
    }
    tf_buffer_ = std::make_unique<tf2_ros::Buffer>();
    tf_listener_ = std::make_unique<tf2_ros::TransformListener>(*tf_buffer_);
    clicked_sub_ = nh.subscribe(clicked_topic, 2, &FaceSegmentationNodelet::onClickedPoint, this);

    it_ = std::make_unique<image_transport::ImageTransport>(nh);
    // The colour and depth streams only while someone (the tracker, rviz) listens.
    lazy_ = std::make_unique<marvis_msgs::LazyInputs>(
        getName(),
        [this] {
          return depth_pub_.getNumSubscribers() + raw_pub_.getNumSubscribers() + info_pub_.getNumSubscribers() +
                     roi_pub_.getNumSubscribers() + cloud_pub_.getNumSubscribers() >
                 0;
        },
        [this] {
          rgb_sub_ = it_->subscribe("rgb/image_rect_color", 2, &FaceSegmentationNodelet::onRgb, this);
          depth_sub_ = it_->subscribe("depth_registered/image_rect", 2, &FaceSegmentationNodelet::onDepth, this);
        },
        [this] {
          rgb_sub_.shutdown();
          depth_sub_.shutdown();
        });
    {
      auto hold = lazy_->hold();
      depth_pub_ = it_->advertise("marvis/segmentation/depth", 2, lazy_->imageCallback(), lazy_->imageCallback());
      raw_pub_ =
          it_->advertise("marvis/segmentation/depth_unfiltered", 2, lazy_->imageCallback(), lazy_->imageCallback());
      info_pub_ = nh.advertise<sensor_msgs::CameraInfo>("marvis/segmentation/camera_info", 2, lazy_->callback(),
                                                        lazy_->callback());
      roi_pub_ = nh.advertise<sensor_msgs::RegionOfInterest>("marvis/segmentation/face_roi", 2, lazy_->callback(),
                                                             lazy_->callback());
      cloud_pub_ =
          nh.advertise<sensor_msgs::PointCloud2>("marvis/segmentation/cloud", 1, lazy_->callback(), lazy_->callback());
    }
    timing_pub_ = nh.advertise<marvis_msgs::StageTiming>("marvis/timing", 10);
    info_sub_ = nh.subscribe("depth_registered/camera_info", 2, &FaceSegmentationNodelet::onInfo, this);
    status_sub_ = nh.subscribe("marvis/tracking/status", 2, &FaceSegmentationNodelet::onStatus, this);
    head_roi_sub_ = nh.subscribe("marvis/tracking/head_roi", 2, &FaceSegmentationNodelet::onHeadRoi, this);
    pairer_ = std::make_unique<FramePairer>(std::uint64_t(gap_s * 1e6));
    worker_ = std::thread([this] { segmentLoop(); });
    lazy_->update();
    watchdog_ = nh.createWallTimer(ros::WallDuration(3.0), &FaceSegmentationNodelet::onWatchdog, this);
  }

  void onReconfigure(const FaceSegmentationConfig& c) {
    std::lock_guard<std::mutex> lock(segmenter_mutex_);
    FaceSegmentationParams p = segmenter_->params();
    p.z_max = float(c.z_max);
    p.bilateral.sigma_d = float(c.bilateral_sigma_d);
    p.bilateral.sigma_c = float(c.bilateral_sigma_c);
    p.bilateral.radius = c.bilateral_radius;
    p.head_width = float(c.head_width);
    p.depth_in_front = float(c.depth_in_front);
    p.depth_behind = float(c.depth_behind);
    p.keep_face_frames = c.keep_face_frames;
    p.blob_after_frames = c.blob_after_frames;
    try {
      segmenter_->setParams(p);
    } catch (const std::exception& e) {
      NODELET_ERROR("face_segmentation: %s; keeping the previous parameters", e.what());
      return;
    }
    restrict_during_reconstruction_ = c.restrict_during_reconstruction;
    detect_every_tracking_ = c.detect_every_while_tracking;
    cloud_every_ = c.cloud_every;
  }

  void onInfo(const sensor_msgs::CameraInfoConstPtr& info) {
    std::lock_guard<std::mutex> lock(mutex_);
    info_ = info;
  }

  void onClickedPoint(const geometry_msgs::PointStampedConstPtr& point) {
    std::lock_guard<std::mutex> lock(mutex_);
    clicked_ = point;  // applied with the next frame, whose depth frame and camera_info it needs
  }

  // The clicked point in depth pixels of this frame's camera, or why not.
  bool clickedPixel(const geometry_msgs::PointStamped& point, const std_msgs::Header& depth_header,
                    const sensor_msgs::CameraInfo& info, cv::Point2f& pixel, std::string& why) const {
    Eigen::Vector3d p(point.point.x, point.point.y, point.point.z);
    if (!point.header.frame_id.empty() && point.header.frame_id != depth_header.frame_id) {
      try {
        p = tf2::transformToEigen(tf_buffer_->lookupTransform(depth_header.frame_id, point.header.frame_id,
                                                              ros::Time(0), ros::Duration(0.1))) *
            p;
      } catch (const tf2::TransformException& e) {
        why = e.what();
        return false;
      }
    }
    if (!(p.z() > 0)) {
      why = "the point lies behind the camera";
      return false;
    }
    const marvis::PinholeCamera k = marvis_msgs::rectifiedCamera(info);
    pixel = cv::Point2f(float(k.fx * p.x() / p.z() + k.cx), float(k.fy * p.y() / p.z() + k.cy));
    if (pixel.x < 0 || pixel.y < 0 || pixel.x >= info.width || pixel.y >= info.height) {
      why = "the point projects outside the depth image";
      return false;
    }
    return true;
  }

  void applyClickedPoint(const std_msgs::Header& depth_header, const sensor_msgs::CameraInfo& info) {
    geometry_msgs::PointStampedConstPtr point;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      point.swap(clicked_);
    }
    if (!point) return;
    cv::Point2f pixel;
    std::string why;
    if (!clickedPixel(*point, depth_header, info, pixel, why)) {
      NODELET_WARN("face_segmentation: clicked point (%s) not used: %s", point->header.frame_id.c_str(), why.c_str());
      return;
    }
    segmenter_->setUserPoint(pixel);
    NODELET_INFO("face_segmentation: user point at depth pixel (%.0f, %.0f) seeds the head", pixel.x, pixel.y);
  }

  void logHeadSource(const SegmentedDepth& seg, bool restricted) {
    if (!restricted || seg.head_source == head_source_) return;
    head_source_ = seg.head_source;
    if (head_source_ == HeadSource::None)
      NODELET_WARN("face_segmentation: no head region (no face, user point or head-sized depth blob)");
    else
      NODELET_INFO("face_segmentation: head region from the %s (%d x %d px at (%d, %d))", toString(head_source_),
                   seg.head_roi.width, seg.head_roi.height, seg.head_roi.x, seg.head_roi.y);
  }

  void onHeadRoi(const sensor_msgs::RegionOfInterestConstPtr& roi) {
    std::lock_guard<std::mutex> lock(mutex_);
    head_roi_ = cv::Rect(int(roi->x_offset), int(roi->y_offset), int(roi->width), int(roi->height));
  }

  void onStatus(const marvis_msgs::TrackingStatusConstPtr& s) {
    reconstructing_ = s->state == marvis_msgs::TrackingStatus::RECONSTRUCTING;
    tracking_ = s->state == marvis_msgs::TrackingStatus::TRACKING;
    lost_ = s->state == marvis_msgs::TrackingStatus::LOST;
  }

  void onWatchdog(const ros::WallTimerEvent&) {
    if (frames_in_ > 0 && frames_out_ == 0)
      NODELET_ERROR("face_segmentation: %d image pairs arrived but none was usable (see the warnings above)",
                    frames_in_.load());
    else if (frames_in_ == 0 && lazy_->active() &&
             (rgb_sub_.getNumPublishers() > 0 || depth_sub_.getNumPublishers() > 0))
      NODELET_WARN_THROTTLE(10, "face_segmentation: no paired colour and depth images yet on %s and %s",
                            rgb_sub_.getTopic().c_str(), depth_sub_.getTopic().c_str());
  }

  void onRgb(const sensor_msgs::ImageConstPtr& rgb) { offer(rgb, false); }
  void onDepth(const sensor_msgs::ImageConstPtr& depth) { offer(depth, true); }

  // Hands an image to the pairer (by its stamp); segments the pair it completes, if any. While
  // the tracker holds the head, a depth frame whose colour image would not be searched for the
  // face is segmented at once, alone (the colour camera exposes 12 ms later, and the chain
  // would wait for it); its colour partner, when it comes, is then passed over.
  void offer(const sensor_msgs::ImageConstPtr& image, bool is_depth) {
    diagnostics_->heard();
    sensor_msgs::ImageConstPtr rgb, depth;
    bool alone = false;
    StampOrder order;
    double gap_ms = 0;
    std::size_t unpaired_depth = 0, unpaired_colour = 0;
    {
      std::lock_guard<std::mutex> lock(pair_mutex_);
      TimedFrame frame;
      frame.device_time_us = image->header.stamp.toNSec() / 1000;
      order = is_depth ? pairer_->depthOrder(frame) : pairer_->colourOrder(frame);
      if (order != StampOrder::Stale) {
        gap_ms = streamGapMs(is_depth ? depth_gaps_ : colour_gaps_, frame.device_time_us, order);
        const std::size_t depth_before = pairer_->droppedDepthCount();
        const std::size_t colour_before = pairer_->droppedColourCount();
        alone = pairUp(image, frame, is_depth, rgb, depth);
        unpaired_depth = pairer_->droppedDepthCount() - depth_before;
        unpaired_colour = pairer_->droppedColourCount() - colour_before;
      }
    }
    const char* stream = is_depth ? "depth" : "colour";
    if (gap_ms > 0)  // the reason without the gap's length, so that the log throttle holds
      diagnostics_->inputProblem(std::string("frames missing in the ") + stream +
                                 " stream (lost by the camera, the driver or the network)");
    if (unpaired_depth > 0) diagnostics_->dropFrame("depth image without a colour image within ~max_stamp_gap", false);
    if (unpaired_colour > 0) diagnostics_->dropFrame("colour image without a depth image within ~max_stamp_gap", false);
    if (order == StampOrder::Stale) {
      diagnostics_->input();
      return diagnostics_->dropFrame(
          std::string(stream) + " image not newer than the last one (a duplicated stamp, or out of order)", false);
    }
    if (order == StampOrder::Restart)
      NODELET_WARN("face_segmentation: %s stamps went back by more than a second: the camera or the replay restarted",
                   stream);
    if (rgb && depth) hand({rgb, depth, alone});
  }

  // A pair to segment, from the image callbacks to the segmenting thread.
  struct Pair {
    sensor_msgs::ImageConstPtr rgb, depth;
    bool alone = false;
  };

  // The callbacks only pair images and hand them over, so that their queues never overflow
  // while a frame is segmented: a frame missing in a stream was lost upstream. When the
  // segmentation is slower than the camera, the newest pair waits and an unsegmented older one
  // is skipped (counted), so that latency does not build up.
  void hand(Pair pair) {
    bool skipped = false;
    {
      std::lock_guard<std::mutex> lock(work_mutex_);
      skipped = next_.has_value();
      next_ = std::move(pair);
    }
    work_cv_.notify_one();
    diagnostics_->superseded(skipped ? 1 : 0, "segmentation");
  }

  void segmentLoop() {
    std::unique_lock<std::mutex> lock(work_mutex_);
    while (true) {
      work_cv_.wait(lock, [this] { return stopping_ || next_.has_value(); });
      if (stopping_) return;
      Pair pair = std::move(*next_);
      next_.reset();
      lock.unlock();
      onImages(pair.rgb, pair.depth, pair.alone);
      lock.lock();
    }
  }

  // The stream's recent frame intervals, to notice frames lost upstream.
  struct StreamGaps {
    std::int64_t last_us = -1;
    std::deque<std::int64_t> intervals_us;
  };
  // Under pair_mutex_: the interval since the stream's last frame (ms) if it exceeds the usual
  // one (the median of the last 15) by 0.8 of it, i.e. a frame at least is missing; else 0.
  static double streamGapMs(StreamGaps& g, std::uint64_t us, StampOrder order) {
    const std::int64_t t = static_cast<std::int64_t>(us);
    const std::int64_t interval = g.last_us < 0 || order == StampOrder::Restart ? -1 : t - g.last_us;
    g.last_us = t;
    if (interval <= 0) return 0;
    double excess_ms = 0;
    if (g.intervals_us.size() >= 5) {
      std::vector<std::int64_t> sorted(g.intervals_us.begin(), g.intervals_us.end());
      std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
      const std::int64_t usual = sorted[sorted.size() / 2];
      if (interval > usual + usual * 4 / 5) excess_ms = double(interval) * 1e-3;
    }
    g.intervals_us.push_back(interval);
    if (g.intervals_us.size() > 15) g.intervals_us.pop_front();
    return excess_ms;
  }

  // Under pair_mutex_: keeps the image and sets the pair it completes, if any; returns whether
  // the pair is a depth frame segmented alone.
  bool pairUp(const sensor_msgs::ImageConstPtr& image, const TimedFrame& frame, bool is_depth,
              sensor_msgs::ImageConstPtr& rgb, sensor_msgs::ImageConstPtr& depth) {
    const std::uint64_t us = frame.device_time_us;
    auto& own = is_depth ? waiting_depth_ : waiting_rgb_;
    own[us] = image;
    while (own.size() > 8) own.erase(own.begin());  // the pairer keeps fewer: these are gone
    if (!is_depth) last_rgb_ = image;
    const bool alone = is_depth && last_rgb_ && !searchesFace(frames_in_ + 1);
    if (alone) {
      segmented_alone_.insert(us);
      while (segmented_alone_.size() > 16) segmented_alone_.erase(segmented_alone_.begin());
      depth = image, rgb = last_rgb_;  // the last colour image only for its size: no detection
    }
    const auto pair = is_depth ? pairer_->addDepth(frame) : pairer_->addColour(frame);
    if (pair) {
      const auto paired_depth = takeUpTo(waiting_depth_, pair->depth.device_time_us);
      const auto paired_rgb = takeUpTo(waiting_rgb_, pair->colour.device_time_us);
      if (!segmented_alone_.erase(pair->depth.device_time_us) && !alone) depth = paired_depth, rgb = paired_rgb;
    }
    return alone;
  }

  // Whether the n-th frame segmented searches the colour image for the face.
  bool searchesFace(int n) const {
    return !tracking_ || detect_every_tracking_ <= 1 || n % detect_every_tracking_ == 0;
  }

  // The image with this stamp, dropping it and every older one.
  static sensor_msgs::ImageConstPtr takeUpTo(std::map<std::uint64_t, sensor_msgs::ImageConstPtr>& waiting,
                                             std::uint64_t us) {
    const auto it = waiting.find(us);
    sensor_msgs::ImageConstPtr image = it == waiting.end() ? nullptr : it->second;
    waiting.erase(waiting.begin(), waiting.upper_bound(us));
    return image;
  }

  // `alone`: the depth frame without its colour image (rgb only gives the colour camera's size).
  void onImages(const sensor_msgs::ImageConstPtr& rgb, const sensor_msgs::ImageConstPtr& depth, bool alone) {
    ++frames_in_;
    diagnostics_->input();
    sensor_msgs::CameraInfoConstPtr info;
    cv::Rect head_roi;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      info = info_;
      head_roi = head_roi_;
    }
    if (!info)
      return diagnostics_->dropFrame("no camera_info received on " +
                                     ros::names::resolve("depth_registered/camera_info") +
                                     ": cannot pass on the depth");
    if (info->width != depth->width || info->height != depth->height)
      return diagnostics_->dropFrame("depth is " + std::to_string(depth->width) + "x" + std::to_string(depth->height) +
                                     " but its camera_info says " + std::to_string(info->width) + "x" +
                                     std::to_string(info->height));
    if (depth->encoding != enc::TYPE_16UC1 && depth->encoding != enc::TYPE_32FC1)
      return diagnostics_->dropFrame("depth encoding " + depth->encoding + " unsupported (16UC1 mm or 32FC1 m)");
    if (rgb->encoding != enc::RGB8 && rgb->encoding != enc::BGR8 && rgb->encoding != enc::MONO8)
      return diagnostics_->dropFrame("colour encoding " + rgb->encoding + " unsupported (rgb8, bgr8, mono8)");
    const auto t0 = std::chrono::steady_clock::now();
    const ros::Time started = ros::Time::now();
    SegmentedDepth seg;
    // The head alone while the model is built, and while the tracker has lost it: relocalising
    // on the whole depth would meet the body and the chair first.
    const bool restrict = restrict_during_reconstruction_ && (reconstructing_ || lost_);
    const marvis::PinholeCamera camera = marvis_msgs::rectifiedCamera(*info);
    try {
      std::lock_guard<std::mutex> lock(segmenter_mutex_);                // not while reconfigured
      if (camera.valid()) segmenter_->setFocalLength(float(camera.fx));  // head sizes in depth pixels
      applyClickedPoint(depth->header, *info);
      const cv::Mat colour = marvis_msgs::imageFromMsg(rgb);
      const cv::Mat d = marvis_msgs::imageFromMsg(depth);
      const bool detect = !alone && searchesFace(frames_in_);
      // While the tracker holds the head, only the depth around it (the tracker's last box).
      seg = segmenter_->process(colour, d, restrict, rgb->encoding == enc::BGR8, detect,
                                tracking_ ? head_roi : cv::Rect());
    } catch (const std::exception& e) {
      return diagnostics_->dropFrame(e.what());
    }
    logHeadSource(seg, restrict);
    ++frames_out_;
    diagnostics_->output(depth->header.stamp);
    diagnostics_->setValue("face", seg.face_detected ? "found" : "not found");
    diagnostics_->setValue("head region", toString(seg.head_source));
    // The camera_info first: a subscriber that just connected (a respawned tracker) then has
    // it when the depth comes, instead of dropping the first frame for the want of it.
    sensor_msgs::CameraInfo info_out = marvis_msgs::rectifiedCameraInfo(*info);
    info_out.header = depth->header;
    info_pub_.publish(info_out);
    depth_pub_.publish(marvis_msgs::depthToMsg(depth->header, seg.depth_m));  // REP 118: NaN for none
    raw_pub_.publish(marvis_msgs::depthToMsg(depth->header, seg.raw_m));
    sensor_msgs::RegionOfInterest roi;
    if (seg.face) {
      roi.x_offset = seg.face->x;
      roi.y_offset = seg.face->y;
      roi.width = seg.face->width;
      roi.height = seg.face->height;
    }
    roi_pub_.publish(roi);
    // Face detection, mapping, cut and filter, and publishing.
    timing_pub_.publish(marvis_msgs::stageTiming(
        depth->header, "segmentation", started,
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count()));
    if (cloud_every_ > 0 && frames_out_ % cloud_every_ == 0 && cloud_pub_.getNumSubscribers() > 0)
      cloud_pub_.publish(cloudOf(seg.depth_m, *info, depth->header));
    if (frames_out_ == 1 || frames_out_ % 300 == 0)
      NODELET_INFO("face_segmentation: %d frames, face %s, detection %.1f ms, filter %.1f ms", frames_out_.load(),
                   seg.face_detected ? "found" : "not found", seg.detect_ms, seg.filter_ms);
  }

  static sensor_msgs::PointCloud2 cloudOf(const cv::Mat& depth, const sensor_msgs::CameraInfo& info,
                                          const std_msgs::Header& header) {
    const marvis::PinholeCamera k = marvis_msgs::rectifiedCamera(info);
    const double fx = k.fx, fy = k.fy, cx = k.cx, cy = k.cy;
    sensor_msgs::PointCloud2 cloud;
    cloud.header = header;
    sensor_msgs::PointCloud2Modifier mod(cloud);
    mod.setPointCloud2FieldsByString(1, "xyz");
    mod.resize(std::size_t(cv::countNonZero(depth)));
    sensor_msgs::PointCloud2Iterator<float> x(cloud, "x"), y(cloud, "y"), z(cloud, "z");
    for (int v = 0; v < depth.rows; ++v)
      for (int u = 0; u < depth.cols; ++u)
        if (const float d = depth.at<float>(v, u); d > 0) {
          *x = float((u - cx) * d / fx);
          *y = float((v - cy) * d / fy);
          *z = d;
          ++x, ++y, ++z;
        }
    return cloud;
  }

  std::unique_ptr<FaceSegmenter> segmenter_;
  std::unique_ptr<image_transport::ImageTransport> it_;
  image_transport::Subscriber rgb_sub_, depth_sub_;
  std::unique_ptr<FramePairer> pairer_;
  std::mutex pair_mutex_;
  std::map<std::uint64_t, sensor_msgs::ImageConstPtr> waiting_rgb_, waiting_depth_;  // by stamp (us)
  StreamGaps depth_gaps_, colour_gaps_;
  sensor_msgs::ImageConstPtr last_rgb_;      // its size stands in for a depth frame segmented alone
  std::set<std::uint64_t> segmented_alone_;  // depth stamps (us) whose colour partner is passed over
  image_transport::Publisher depth_pub_, raw_pub_;
  ros::Publisher info_pub_, roi_pub_, cloud_pub_, timing_pub_;
  ros::Subscriber info_sub_, status_sub_, clicked_sub_, head_roi_sub_;
  cv::Rect head_roi_;  // the tracker's, depth pixels (empty: not tracking)
  std::unique_ptr<tf2_ros::Buffer> tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;
  geometry_msgs::PointStampedConstPtr clicked_;  // the latest click not yet applied
  HeadSource head_source_ = HeadSource::None;
  ros::WallTimer watchdog_;
  std::mutex mutex_;
  std::unique_ptr<marvis_msgs::StageDiagnostics> diagnostics_;
  std::mutex segmenter_mutex_;  // the segmenter, between frames and reconfiguration
  boost::recursive_mutex config_mutex_;
  std::unique_ptr<dynamic_reconfigure::Server<FaceSegmentationConfig>> reconfigure_;
  sensor_msgs::CameraInfoConstPtr info_;
  std::atomic<bool> restrict_during_reconstruction_{true};  // these three: also set by reconfiguration
  std::atomic<bool> reconstructing_{true}, tracking_{false}, lost_{false};
  std::atomic<int> detect_every_tracking_{1};
  std::atomic<int> cloud_every_{5};
  std::atomic<int> frames_in_{0}, frames_out_{0};
  std::mutex work_mutex_;
  std::condition_variable work_cv_;
  std::optional<Pair> next_;  // the newest pair not yet segmented
  bool stopping_ = false;
  std::thread worker_;                             // segmentLoop(); joined in the destructor
  std::unique_ptr<marvis_msgs::LazyInputs> lazy_;  // uses the publishers and subscribers above
};

}  // namespace marvis_tracking

PLUGINLIB_EXPORT_CLASS(marvis_tracking::FaceSegmentationNodelet, nodelet::Nodelet)
