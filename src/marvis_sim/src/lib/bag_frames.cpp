#include "marvis_sim/bag_frames.hpp"

#include <fstream>
#include <optional>

#include "marvis_tracking/camera_calibration_msg.hpp"

#include <cv_bridge/cv_bridge.h>
#include <geometry_msgs/PoseStamped.h>
#include <ros/serialization.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/image_encodings.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <iterator>
#include <map>
#include <set>
#include <stdexcept>
#include <vector>

namespace marvis_sim {

namespace {

using StampNs = std::uint64_t;

StampNs toNs(const ros::Time& t) { return StampNs(t.sec) * 1000000000ULL + t.nsec; }

// Header stamp of a message whose first field is a std_msgs/Header (seq, sec, nsec), read
// from its serialized bytes so that counting frames does not decode whole images.
StampNs headerStamp(const rosbag::MessageInstance& m) {
  std::vector<std::uint8_t> bytes(m.size());
  ros::serialization::OStream stream(bytes.data(), std::uint32_t(bytes.size()));
  m.write(stream);
  if (bytes.size() < 12) throw std::runtime_error("message on " + m.getTopic() + " has no header");
  std::uint32_t sec, nsec;
  std::memcpy(&sec, bytes.data() + 4, 4);
  std::memcpy(&nsec, bytes.data() + 8, 4);
  return StampNs(sec) * 1000000000ULL + nsec;
}

Eigen::Isometry3d toIsometry(const geometry_msgs::Pose& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  T.linear() = Eigen::Quaterniond(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z)
                   .normalized()
                   .toRotationMatrix();
  return T;
}

cv::Mat depthToMm(const sensor_msgs::Image& msg) {
  namespace enc = sensor_msgs::image_encodings;
  if (msg.encoding == enc::TYPE_16UC1 || msg.encoding == enc::MONO16)
    return cv_bridge::toCvCopy(msg, enc::TYPE_16UC1)->image;
  if (msg.encoding != enc::TYPE_32FC1)
    throw std::runtime_error("depth encoding '" + msg.encoding + "' (expected 16UC1 in mm or 32FC1 in m)");
  const cv::Mat metres = cv_bridge::toCvShare(msg, nullptr, enc::TYPE_32FC1)->image;
  cv::Mat mm(metres.size(), CV_16UC1);
  for (int y = 0; y < metres.rows; ++y)
    for (int x = 0; x < metres.cols; ++x) {
      const float z = metres.at<float>(y, x);
      mm.at<std::uint16_t>(y, x) =
          std::isfinite(z) && z > 0 && z < 65.535f ? std::uint16_t(std::lround(z * 1000.0f)) : 0;
    }
  return mm;
}

}  // namespace

struct BagFrameReader::Impl {
  struct Parts {
    sensor_msgs::ImageConstPtr rgb, depth;
    sensor_msgs::CameraInfoConstPtr info;
    geometry_msgs::PoseStampedConstPtr pose;
  };

  std::string path;
  BagTopics topics;
  rosbag::Bag bag;
  std::vector<StampNs> frames;          // stamps of the complete frames, ascending
  std::set<StampNs> with_ground_truth;  // stamps that also have a pose
  std::size_t next_frame = 0;
  std::unique_ptr<rosbag::View> view;
  rosbag::View::iterator it;
  std::map<StampNs, Parts> pending;  // messages read ahead of the frame being assembled

  std::map<StampNs, StampNs> frame_of_colour;  // colour stamps paired with another depth stamp
  bool rectify = true;
  marvis_tracking::DepthPattern depth_pattern;
  std::optional<marvis_tracking::Rectifier> rectifier;  // of the last camera_info

  // As the graph's Rectify nodelets do: the images in the pinhole camera of P.
  const marvis_tracking::Rectifier& rectifierFor(const sensor_msgs::CameraInfo& info, const std::string& where) {
    marvis_tracking::CameraCalibration c = marvis_tracking::calibrationOf(info);
    if (!rectify) c.D.clear(), c.P = {};
    if (rectifier && rectifier->camera() == c) return *rectifier;
    auto made = marvis_tracking::Rectifier::create(c);
    if (!made.ok()) throw std::runtime_error(where + "depth camera_info: " + made.error());
    rectifier = made.value();
    return *rectifier;
  }

  // First pass: which depth stamps have their camera_info and a colour image (the same
  // stamp, or the nearest one within kMaxColourDepthGap), and which a ground-truth pose.
  void indexFrames() {
    std::set<StampNs> colour, depth, info;
    rosbag::View all(bag, rosbag::TopicQuery({topics.rgb, topics.depth, topics.depth_info, topics.ground_truth}));
    for (const rosbag::MessageInstance& m : all) {
      const std::string& t = m.getTopic();
      const StampNs s = headerStamp(m);
      (t == topics.rgb          ? colour
       : t == topics.depth      ? depth
       : t == topics.depth_info ? info
                                : with_ground_truth)
          .insert(s);
    }
    const char* names[3] = {"colour", "depth", "depth camera_info"};
    const std::string* topic_names[3] = {&topics.rgb, &topics.depth, &topics.depth_info};
    const std::set<StampNs>* sets[3] = {&colour, &depth, &info};
    for (int i = 0; i < 3; ++i)
      if (sets[i]->empty())
        throw std::runtime_error("bag '" + path + "' has no " + names[i] + " messages on " + *topic_names[i]);
    for (StampNs s : depth) {
      if (!info.count(s)) continue;
      const auto c = nearestColour(colour, s);
      if (c == colour.end()) continue;
      frames.push_back(s);
      if (*c != s) frame_of_colour[*c] = s;
      colour.erase(c);  // one colour image serves one frame
    }
  }

  static std::set<StampNs>::iterator nearestColour(std::set<StampNs>& colour, StampNs s) {
    const auto exact = colour.find(s);
    if (exact != colour.end()) return exact;
    const StampNs gap = StampNs(kMaxColourDepthGap * 1e9);
    auto best = colour.end();
    const auto after = colour.lower_bound(s);
    if (after != colour.end() && *after - s <= gap) best = after;
    if (after != colour.begin()) {
      const auto before = std::prev(after);
      if (s - *before <= gap && (best == colour.end() || s - *before < *best - s)) best = before;
    }
    return best;
  }

  bool ready(const Parts& p, StampNs stamp) const {
    return p.rgb && p.depth && p.info && (p.pose || !with_ground_truth.count(stamp));
  }

  void store(const rosbag::MessageInstance& m) {
    const std::string& t = m.getTopic();
    if (t == topics.ground_truth) {
      auto pose = m.instantiate<geometry_msgs::PoseStamped>();
      if (pose) pending[toNs(pose->header.stamp)].pose = pose;
    } else if (t == topics.depth_info) {
      auto info = m.instantiate<sensor_msgs::CameraInfo>();
      if (info) pending[toNs(info->header.stamp)].info = info;
    } else if (auto image = m.instantiate<sensor_msgs::Image>()) {
      StampNs s = toNs(image->header.stamp);
      if (t == topics.rgb)
        if (auto paired = frame_of_colour.find(s); paired != frame_of_colour.end()) s = paired->second;
      Parts& p = pending[s];
      (t == topics.rgb ? p.rgb : p.depth) = image;
    }
  }

  RgbdFrame convert(StampNs stamp, const Parts& p) {
    RgbdFrame f;
    f.stamp = stamp * 1e-9;
    f.rgb_stamp = p.rgb->header.stamp.toSec();
    const std::string where = "bag '" + path + "' at stamp " + std::to_string(f.stamp) + ": ";
    try {
      f.rgb = cv_bridge::toCvCopy(p.rgb, sensor_msgs::image_encodings::RGB8)->image;
      f.depth_mm = depthToMm(*p.depth);
    } catch (const std::exception& e) {
      throw std::runtime_error(where + e.what());
    }
    f.width = int(p.info->width);
    f.height = int(p.info->height);
    if (f.depth_mm.cols != f.width || f.depth_mm.rows != f.height || f.rgb.size() != f.depth_mm.size())
      throw std::runtime_error(where + "colour " + std::to_string(f.rgb.cols) + "x" + std::to_string(f.rgb.rows) +
                               ", depth " + std::to_string(f.depth_mm.cols) + "x" + std::to_string(f.depth_mm.rows) +
                               " and camera_info " + std::to_string(f.width) + "x" + std::to_string(f.height) +
                               " differ (depth must be registered to colour)");
    const marvis_tracking::Rectifier& r = rectifierFor(*p.info, where);
    try {
      f.depth_mm = r.rectifyDepth(marvis_tracking::removeDepthPattern(depth_pattern, f.depth_mm));
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(where + e.what());
    }
    f.rgb = r.rectifyColour(f.rgb);
    f.fx = r.intrinsics().fx, f.fy = r.intrinsics().fy, f.cx = r.intrinsics().cx, f.cy = r.intrinsics().cy;
    if (p.pose) {
      f.has_ground_truth = true;
      f.camera_from_head_gt = toIsometry(p.pose->pose);
    }
    return f;
  }
};

BagFrameReader::BagFrameReader(const std::string& bag_path, const BagTopics& topics, bool rectify,
                               const marvis_tracking::DepthPattern& depth_pattern)
    : impl_(std::make_unique<Impl>()) {
  impl_->path = bag_path;
  impl_->rectify = rectify;
  impl_->depth_pattern = depth_pattern;
  impl_->topics = topics;
  try {
    impl_->bag.open(bag_path, rosbag::bagmode::Read);
    impl_->indexFrames();
  } catch (const rosbag::BagException& e) {
    throw std::runtime_error("cannot read bag '" + bag_path + "': " + e.what());
  }
  impl_->view = std::make_unique<rosbag::View>(
      impl_->bag, rosbag::TopicQuery({topics.rgb, topics.depth, topics.depth_info, topics.ground_truth}));
  impl_->it = impl_->view->begin();
}

BagFrameReader::~BagFrameReader() = default;

std::size_t BagFrameReader::size() const { return impl_->frames.size(); }

const std::string& BagFrameReader::path() const { return impl_->path; }

bool BagFrameReader::next(RgbdFrame& frame) {
  Impl& d = *impl_;
  if (d.next_frame >= d.frames.size()) return false;
  const StampNs stamp = d.frames[d.next_frame];
  try {
    while (!(d.pending.count(stamp) && d.ready(d.pending[stamp], stamp))) {
      if (d.it == d.view->end())
        throw std::runtime_error("bag '" + d.path + "' ended before the frame at " + std::to_string(stamp * 1e-9) +
                                 " was complete (was it modified while being read?)");
      d.store(*d.it);
      ++d.it;
    }
  } catch (const rosbag::BagException& e) {
    throw std::runtime_error("cannot read bag '" + d.path + "': " + e.what());
  }
  frame = d.convert(stamp, d.pending[stamp]);
  // Everything up to this stamp is done: parts of incomplete earlier stamps are dropped.
  d.pending.erase(d.pending.begin(), d.pending.upper_bound(stamp));
  ++d.next_frame;
  return true;
}

std::string sidecarValue(const std::string& bag_path, const std::string& key) {
  const bool has_suffix = bag_path.size() > 4 && bag_path.compare(bag_path.size() - 4, 4, ".bag") == 0;
  std::ifstream in((has_suffix ? bag_path.substr(0, bag_path.size() - 4) : bag_path) + ".yaml");
  for (std::string line; std::getline(in, line);)
    if (line.rfind(key + ": ", 0) == 0) return line.substr(key.size() + 2);
  return "";
}

std::string sidecarEnvironment(const std::string& bag_path) {
  std::string env = sidecarValue(bag_path, "environment");
  env = env.substr(env.find_last_of('/') + 1);
  return env.substr(0, env.rfind(".hdr"));
}

}  // namespace marvis_sim
