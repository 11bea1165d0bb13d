// Reads the short test recordings (made by `make recordings-test`) through BagFrameReader and
// checks the frames against the recording's ground-truth sidecar (TUM file); and a small bag
// written here with what real recordings may hold (other encodings, gaps, any order).
#include "marvis_sim/bag_frames.hpp"

#include <geometry_msgs/PoseStamped.h>
#include <gtest/gtest.h>
#include <rosbag/bag.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/image_encodings.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

using namespace marvis_sim;

namespace {
const std::string kBags = std::string(MARVIS_ROOT) + "/bags/test/";

struct TumPose {
  double stamp;
  Eigen::Vector3d t;
  Eigen::Quaterniond q;
};

std::vector<TumPose> readTum(const std::string& path) {
  std::ifstream in(path);
  std::vector<TumPose> poses;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream s(line);
    TumPose p;
    double qx, qy, qz, qw;
    s >> p.stamp >> p.t.x() >> p.t.y() >> p.t.z() >> qx >> qy >> qz >> qw;
    p.q = Eigen::Quaterniond(qw, qx, qy, qz);
    poses.push_back(p);
  }
  return poses;
}
}  // namespace

TEST(BagFrameReader, StreamsEveryFrameWithItsGroundTruth) {
  BagFrameReader reader(kBags + "headsq_scan_3s.bag");
  const std::vector<TumPose> truth = readTum(kBags + "headsq_scan_3s_groundtruth.tum");
  ASSERT_EQ(truth.size(), 90u);
  EXPECT_EQ(reader.size(), 90u);
  RgbdFrame f;
  std::size_t n = 0;
  double last = -1;
  while (reader.next(f)) {
    ASSERT_LT(n, truth.size());
    EXPECT_GT(f.stamp, last);
    last = f.stamp;
    EXPECT_NEAR(f.stamp, truth[n].stamp, 1e-6);
    ASSERT_TRUE(f.has_ground_truth);
    EXPECT_LT((f.camera_from_head_gt.translation() - truth[n].t).norm(), 1e-6);
    EXPECT_LT(Eigen::AngleAxisd(f.camera_from_head_gt.linear().transpose() * truth[n].q.toRotationMatrix()).angle(),
              1e-5);
    EXPECT_EQ(f.rgb.type(), CV_8UC3);
    EXPECT_EQ(f.depth_mm.type(), CV_16UC1);
    EXPECT_EQ(f.rgb.size(), f.depth_mm.size());
    EXPECT_EQ(f.width, f.depth_mm.cols);
    EXPECT_EQ(f.height, f.depth_mm.rows);
    EXPECT_GT(f.fx, 100);
    EXPECT_NEAR(f.cx, f.width / 2.0, f.width / 4.0);
    // The head is about 0.7 m away: the depth at the centre of its projection says so.
    const Eigen::Vector3d c = f.camera_from_head_gt.translation();
    const int u = int(f.fx * c.x() / c.z() + f.cx), v = int(f.fy * c.y() / c.z() + f.cy);
    ASSERT_TRUE(u >= 0 && u < f.width && v >= 0 && v < f.height);
    const int d = f.depth_mm.at<std::uint16_t>(v, u);
    EXPECT_GT(d, 1000 * c.z() - 150);
    EXPECT_LT(d, 1000 * c.z());
    ++n;
  }
  EXPECT_EQ(n, 90u);
  EXPECT_FALSE(reader.next(f));
}

TEST(BagFrameReader, MissingBagOrTopicIsAClearError) {
  try {
    BagFrameReader reader(kBags + "no_such.bag");
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no_such.bag"), std::string::npos) << e.what();
  }
  BagTopics wrong;
  wrong.depth = "/camera/depth/image_raw";
  try {
    BagFrameReader reader(kBags + "chris_t1_scan_2s.bag", wrong);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/camera/depth/image_raw"), std::string::npos) << e.what();
  }
}

// A bag written here: bgr8 colour, 32FC1 depth in metres, depth received late, one
// stamp without depth (skipped) and one without a pose (no ground truth).
namespace {

sensor_msgs::Image makeImage(const std::string& encoding, int w, int h, int bytes_per_pixel, const ros::Time& t) {
  sensor_msgs::Image im;
  im.header.stamp = t;
  im.header.frame_id = "camera_rgb_optical_frame";
  im.width = w;
  im.height = h;
  im.encoding = encoding;
  im.step = w * bytes_per_pixel;
  im.data.assign(im.step * h, 0);
  return im;
}

}  // namespace

TEST(BagFrameReader, PairsByStampAndConvertsEncodings) {
  const std::string path = ::testing::TempDir() + "bag_frames_synthetic.bag";
  const int w = 8, h = 6;
  {
    rosbag::Bag bag(path, rosbag::bagmode::Write);
    const ros::Time t0(100, 0);
    for (int i = 0; i < 4; ++i) {
      const ros::Time t = t0 + ros::Duration(0.1 * i);
      sensor_msgs::Image rgb = makeImage(sensor_msgs::image_encodings::BGR8, w, h, 3, t);
      rgb.data[0] = 10;   // blue of pixel (0, 0)
      rgb.data[2] = 200;  // red
      bag.write("/camera/rgb/image_raw", t, rgb);
      if (i != 1) {
        sensor_msgs::Image depth = makeImage(sensor_msgs::image_encodings::TYPE_32FC1, w, h, 4, t);
        const float z = 0.5f + 0.1f * i, nan = std::nanf("");
        std::memcpy(&depth.data[0], &z, 4);
        std::memcpy(&depth.data[4], &nan, 4);
        // received after the next frame's colour: pairing goes by header stamp, not bag time
        bag.write("/camera/depth_registered/image_raw", t + ros::Duration(0.15), depth);
      }
      sensor_msgs::CameraInfo info;
      info.header.stamp = t;
      info.width = w;
      info.height = h;
      info.K = {5.0, 0, 4.0, 0, 6.0, 3.0, 0, 0, 1};
      bag.write("/camera/depth_registered/camera_info", t, info);
      if (i != 2) {
        geometry_msgs::PoseStamped pose;
        pose.header.stamp = t;
        pose.pose.position.z = 0.7 + i;
        pose.pose.orientation.w = 1;
        bag.write("/marvis/ground_truth/head_pose", t + ros::Duration(0.05), pose);
      }
    }
  }
  BagFrameReader reader(path);
  EXPECT_EQ(reader.size(), 3u);
  RgbdFrame f;
  const int expected_index[] = {0, 2, 3};
  for (int n = 0; n < 3; ++n) {
    ASSERT_TRUE(reader.next(f));
    const int i = expected_index[n];
    EXPECT_NEAR(f.stamp, 100 + 0.1 * i, 1e-6);
    EXPECT_EQ(f.rgb.at<cv::Vec3b>(0, 0), cv::Vec3b(200, 0, 10));  // RGB order
    EXPECT_EQ(f.depth_mm.at<std::uint16_t>(0, 0), 500 + 100 * i);
    EXPECT_EQ(f.depth_mm.at<std::uint16_t>(0, 1), 0);  // NaN: no reading
    EXPECT_DOUBLE_EQ(f.fx, 5.0);
    EXPECT_DOUBLE_EQ(f.fy, 6.0);
    EXPECT_DOUBLE_EQ(f.cx, 4.0);
    EXPECT_DOUBLE_EQ(f.cy, 3.0);
    EXPECT_EQ(f.has_ground_truth, i != 2);
    if (f.has_ground_truth) EXPECT_NEAR(f.camera_from_head_gt.translation().z(), 0.7 + i, 1e-9);
  }
  EXPECT_FALSE(reader.next(f));
  std::remove(path.c_str());
}

// Colour captured at another instant than depth (a real sensor, or --realism real): each depth
// frame takes the colour nearest to it within kMaxColourDepthGap, before or after.
TEST(BagFrameReader, PairsColourStampedNearDepth) {
  const std::string path = ::testing::TempDir() + "bag_frames_offset.bag";
  const int w = 4, h = 3;
  const double offsets[] = {0.012, -0.012, 0.0, 0.03};  // the last is too far: no frame
  {
    rosbag::Bag bag(path, rosbag::bagmode::Write);
    for (int i = 0; i < 4; ++i) {
      const ros::Time t = ros::Time(200, 0) + ros::Duration(i / 10.0);
      const ros::Time tc = t + ros::Duration(offsets[i]);
      sensor_msgs::Image rgb = makeImage(sensor_msgs::image_encodings::RGB8, w, h, 3, tc);
      rgb.data[0] = std::uint8_t(10 + i);
      bag.write("/camera/rgb/image_raw", tc, rgb);
      sensor_msgs::Image depth = makeImage(sensor_msgs::image_encodings::TYPE_16UC1, w, h, 2, t);
      bag.write("/camera/depth_registered/image_raw", t, depth);
      sensor_msgs::CameraInfo info;
      info.header.stamp = t;
      info.width = w;
      info.height = h;
      info.K = {5.0, 0, 2.0, 0, 5.0, 1.5, 0, 0, 1};
      bag.write("/camera/depth_registered/camera_info", t, info);
    }
  }
  BagFrameReader reader(path);
  EXPECT_EQ(reader.size(), 3u);
  RgbdFrame f;
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(reader.next(f));
    EXPECT_NEAR(f.stamp, 200 + i / 10.0, 1e-6);
    EXPECT_NEAR(f.rgb_stamp - f.stamp, offsets[i], 1e-6);
    EXPECT_EQ(f.rgb.at<cv::Vec3b>(0, 0)[0], 10 + i);
  }
  EXPECT_FALSE(reader.next(f));
  std::remove(path.c_str());
}
