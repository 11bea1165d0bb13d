// Reads the short test recordings (made by `make recordings-test`) through BagFrameReader and
// checks the frames against the recording's ground-truth sidecar (TUM file).
#include "marvis_sim/bag_frames.hpp"

#include <gtest/gtest.h>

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
    EXPECT_LT(Eigen::AngleAxisd(f.camera_from_head_gt.linear().transpose() * truth[n].q.toRotationMatrix()).angle(), 1e-5);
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
