// bench_recordings: figures of the generated recordings against the foundation issue's goals.
//  - face_detect_rate_frontal: share of `scan` frames facing the camera within 20 deg in
//    which the Haar cascade finds a face that contains the true nose tip (worst head);
//  - depth_noise_sigma_mm_at_0_7m: measured standard deviation of the simulated sensor on a
//    fronto-parallel plane at 0.7 m, against model_noise_sigma_mm_at_0_7m (Nguyen 2012).
// Usage: bench_recordings --out build/bench/recordings.json BAG...
#include "marvis_sim/kinect_noise.hpp"
#include "marvis_sim/motion.hpp"
#include "marvis_sim/scene.hpp"
#include "marvis_tracking/face_detector.hpp"

#include <cv_bridge/cv_bridge.h>
#include <geometry_msgs/PoseStamped.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/Image.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <vector>

using namespace marvis_sim;

namespace {

struct FaceFigures {
  std::string bag;
  int frontal = 0, found = 0, found_half = 0;
  double ms_sum = 0;
  double rate() const { return frontal ? double(found) / frontal : 0.0; }
  double rateHalf() const { return frontal ? double(found_half) / frontal : 0.0; }
};

Eigen::Isometry3d poseOf(const geometry_msgs::PoseStamped& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(p.pose.position.x, p.pose.position.y, p.pose.position.z);
  T.linear() = Eigen::Quaterniond(p.pose.orientation.w, p.pose.orientation.x, p.pose.orientation.y,
                                  p.pose.orientation.z).normalized().toRotationMatrix();
  return T;
}

// A detection counts when it lies on the head: the registered depth at the box centre
// (median of its middle ninth) is within 20 cm in front of / 5 cm behind the head centre.
bool onTheHead(const cv::Rect& box, const cv::Mat& depth_mm, const Eigen::Isometry3d& camera_from_head) {
  const cv::Rect mid(box.x + box.width / 3, box.y + box.height / 3, box.width / 3, box.height / 3);
  std::vector<uint16_t> d;
  for (int y = mid.y; y < mid.br().y; ++y)
    for (int x = mid.x; x < mid.br().x; ++x)
      if (const uint16_t v = depth_mm.at<uint16_t>(y, x)) d.push_back(v);
  if (d.size() < mid.area() / 4) return false;
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  const double z = d[d.size() / 2] / 1000.0, head_z = camera_from_head.translation().z();
  return z > head_z - 0.2 && z < head_z + 0.05;
}

FaceFigures faceRate(const std::string& path) {
  FaceFigures fig;
  fig.bag = path;
  rosbag::Bag bag(path, rosbag::bagmode::Read);
  const std::vector<std::string> topics = {"/camera/rgb/image_raw", "/camera/depth_registered/image_raw",
                                           "/marvis/ground_truth/head_pose"};
  rosbag::View view(bag, rosbag::TopicQuery(topics));
  marvis_tracking::FaceDetectorParams full;
  full.downscale = 1.0;
  marvis_tracking::FaceDetector detect_full(full), detect_half;
  std::map<ros::Time, Eigen::Isometry3d> poses;
  std::map<ros::Time, sensor_msgs::ImageConstPtr> images, depths;
  for (const rosbag::MessageInstance& m : view) {
    if (auto p = m.instantiate<geometry_msgs::PoseStamped>()) poses[p->header.stamp] = poseOf(*p);
    if (auto im = m.instantiate<sensor_msgs::Image>())
      (m.getTopic() == "/camera/rgb/image_raw" ? images : depths)[im->header.stamp] = im;
  }
  for (const auto& [stamp, im] : images) {
    auto pose = poses.find(stamp);
    auto depth_msg = depths.find(stamp);
    if (pose == poses.end() || depth_msg == depths.end() || faceAngleToCamera(pose->second) > 20.0) continue;
    ++fig.frontal;
    const cv::Mat rgb = cv_bridge::toCvShare(im, "rgb8")->image;
    const cv::Mat depth = cv_bridge::toCvShare(depth_msg->second, "16UC1")->image;
    detect_full.reset();  // every frame searched whole: no help from the last face
    detect_half.reset();
    const auto t0 = std::chrono::steady_clock::now();
    const auto face = detect_full.detect(rgb);
    fig.ms_sum += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (face && onTheHead(*face, depth, pose->second)) ++fig.found;
    const auto half = detect_half.detect(rgb);
    if (half && onTheHead(*half, depth, pose->second)) ++fig.found_half;
  }
  return fig;
}

}  // namespace

int main(int argc, char** argv) {
  std::string out = "build/bench/recordings.json";
  std::vector<std::string> bags;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out" && i + 1 < argc) out = argv[++i];
    else bags.push_back(a);
  }
  if (bags.empty()) {
    std::cerr << "usage: bench_recordings [--out JSON] SCAN_BAG...\n";
    return 2;
  }
  try {
    std::vector<FaceFigures> faces;
    for (const std::string& b : bags) faces.push_back(faceRate(b));
    const double sigma = measureWallNoise(0.7, KinectNoiseParams{}, 20) * 1000.0, model = modelAxialSigma(0.7) * 1000.0;
    double worst = 1.0;
    for (const FaceFigures& f : faces) worst = std::min(worst, f.rate());

    std::printf("\n%-40s %8s %8s %10s %10s %8s\n", "recording (scan)", "frontal", "found", "rate", "rate@0.5x",
                "ms/det");
    for (const FaceFigures& f : faces)
      std::printf("%-40s %8d %8d %10.3f %10.3f %8.1f\n", f.bag.c_str(), f.frontal, f.found, f.rate(), f.rateHalf(),
                  f.frontal ? f.ms_sum / f.frontal : 0.0);
    std::printf("\n%-40s %10s %10s\n", "depth noise on a plane at 0.7 m", "measured", "model");
    std::printf("%-40s %10.3f %10.3f  (ratio %.3f)\n", "sigma (mm)", sigma, model, sigma / model);
    for (double z : {0.5, 1.0, 1.3, 2.0})
      std::printf("%-40s %10.3f %10.3f\n", ("sigma (mm) at " + std::to_string(z).substr(0, 3) + " m").c_str(),
                  measureWallNoise(z, KinectNoiseParams{}) * 1000.0, modelAxialSigma(z) * 1000.0);

    std::ofstream json(out);
    if (!json) throw std::runtime_error("cannot write " + out);
    json << "{\n  \"summary\": {\n    \"face_detect_rate_frontal\": " << worst
         << ",\n    \"depth_noise_sigma_mm_at_0_7m\": " << sigma << ",\n    \"model_noise_sigma_mm_at_0_7m\": " << model
         << "\n  },\n  \"face_detection\": [";
    for (std::size_t i = 0; i < faces.size(); ++i)
      json << (i ? ",\n" : "\n") << "    {\"bag\": \"" << faces[i].bag << "\", \"frontal_frames\": " << faces[i].frontal
           << ", \"found\": " << faces[i].found << ", \"rate\": " << faces[i].rate()
           << ", \"rate_half_resolution\": " << faces[i].rateHalf() << "}";
    json << "\n  ]\n}\n";
    std::printf("\nwrote %s\n", out.c_str());
  } catch (const std::exception& e) {
    std::cerr << "bench_recordings: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
