// generate_recording: renders an RGB-D recording of a real CT/MRI head with exact ground
// truth and writes it as a rosbag (lz4) with the topics, encodings, camera_info and frames
// of depth_capture. Thin ROS adapter: all rendering lives in the marvis_sim library.
#include "marvis_sim/recording.hpp"
#include "marvis_tracking/camera_calibration_msg.hpp"
#include "marvis_tracking/camera_tf_layout.hpp"
#include "marvis_tracking/rectification.hpp"

#include <cv_bridge/cv_bridge.h>
#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <marvis_msgs/ExposureBracket.h>
#include <rosbag/bag.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <tf2_msgs/TFMessage.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <dlfcn.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <sys/stat.h>
#include <vector>

using namespace marvis_sim;

namespace {

const char* kUsage = R"(usage: generate_recording --out BAG [options]
  --head NAME          preset head: headsq (CT), chris_t1 (MRI)              [headsq]
  --volume PATH        volume file instead of a preset (.mhd .mha .nii .nii.gz); it must
                       show a face in front with the axes given, or it is refused
  --iso VALUE          skin iso-value (preset's by default)
  --anterior AXIS --superior AXIS   anatomy of a custom volume, e.g. -y +z
  --extend-inferior MM continue a head cut off below by a tapered extrusion (preset's)
  --script NAME        scan | live | fast | occlusion | leave | still | scan_live | scan_occlusion | distance
                       | wall                                                     [live]
                       (distance: the head from 0.5 m to 1.2 m and back, 20 s; wall: no head,
                       a flat wall from 0.5 m to 1.1 m and back, tilting, 12 s, depth and
                       camera_info only: the sensor's depth pattern calibration,
                       calibrate_depth_pattern; one seed is one sensor, one pattern)
  --distance M         the head's mean distance from the camera, 0.4-3.5      [0.75]
  --scan-seconds S     scan_live, scan_occlusion: length of the scan before the rest  [7.5]
  --trajectory FILE    TUM trajectory (time tx ty tz qx qy qz qw) instead of a script
  --duration S         seconds (script's own length by default)
  --seed N             random seed; output is deterministic for a seed      [1]
  --probe PATH         HDR environment (lat-long)                           [wells.hdr]
  --face PATH          face photo projected on the face, 'none' for skin  [astronaut.png]
  --data DIR           shared data folder                                   [../shared/data]
  --no-noise           ideal depth (no sensor noise)
  --realism NAME       real: all of the following on; clean: the head alone, ideal   [real]
                       pinhole, independent noise (the recordings before issue 14)
                       (body, fixed-pattern depth noise, lens, time offset, auto-exposure)
  --no-body / --body   without / with the neck, shoulders, torso and chair back
  --fixed-noise F,B    shares of the depth noise variance fixed per seed: a correlated
                       pattern F and row banding B ('none' = 0,0)        [real: 0.35,0.10]
  --distortion K1,K2[,P1,P2[,K3]]  plumb_bob lens of colour and depth, 'none'
                       [real: Kinect v1 RGB, Burrus: 0.2645,-0.8399,-0.0020,0.0014,0.9119]
  --time-offset-ms MS  colour captured and stamped MS after depth, |MS| <= 16  [real: 12]
  --no-auto-exposure / --auto-exposure   colour exposure drifting and stepping  [real: on]
  --probe-bracket N    the probe camera cycles N exposures (its automatic one, then
                       each --probe-bracket-stops darker) and each cycle is also written
                       on /probe_camera/bracket (marvis_msgs/ExposureBracket)   [1: off]
  --probe-bracket-stops S                                                  [4.5]
  --png-dir DIR        also write every Nth frame as PNG (see --png-every)
  --png-every N        [30]
  --if-changed         skip when BAG exists and was made from the same inputs
)";

struct Options {
  std::string out, head = "headsq", volume, probe, face, data = "../shared/data", png_dir;
  int png_every = 30;
  bool if_changed = false;
  RecordingConfig config;
  bool iso_set = false, axes_set = false;
  double extension = -1;         // < 0: the preset's
  std::string realism = "real";  // what a Kinect beside a seated patient sees (issue 14)
};

// "a,b,c" -> numbers; throws std::invalid_argument on anything else.
std::vector<double> parseList(const std::string& text) {
  std::vector<double> out;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    std::size_t used = 0;
    out.push_back(std::stod(item, &used));
    if (used != item.size()) throw std::invalid_argument("not a number: " + item);
  }
  return out;
}

[[noreturn]] void die(const std::string& message) {
  std::cerr << "generate_recording: " << message << "\n";
  std::exit(2);
}

Options parse(int argc, char** argv) {
  Options o;
  std::map<std::string, std::string> values;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::cout << kUsage;
      std::exit(0);
    }
    if (a == "--no-noise") {
      o.config.noise.enabled = false;
      continue;
    }
    if (a == "--if-changed") {
      o.if_changed = true;
      continue;
    }
    if (a == "--no-body" || a == "--body" || a == "--no-auto-exposure" || a == "--auto-exposure") {
      values[a.substr(2)] = "";  // applied after the realism preset, whatever the order
      continue;
    }
    if (a.rfind("--", 0) != 0 || i + 1 >= argc) die("bad argument '" + a + "'\n" + kUsage);
    values[a.substr(2)] = argv[++i];
  }
  auto take = [&](const std::string& k, std::string& dst) {
    auto it = values.find(k);
    if (it != values.end()) {
      dst = it->second;
      values.erase(it);
      return true;
    }
    return false;
  };
  std::string s;
  take("out", o.out);
  take("head", o.head);
  take("volume", o.volume);
  take("probe", o.probe);
  take("face", o.face);
  take("data", o.data);
  take("png-dir", o.png_dir);
  take("trajectory", o.config.trajectory_path);
  take("script", o.config.motion.script);
  try {
    if (take("iso", s)) {
      o.config.iso_value = std::stof(s);
      o.iso_set = true;
    }
    if (take("anterior", o.config.anatomy.anterior)) o.axes_set = true;
    if (take("superior", o.config.anatomy.superior)) o.axes_set = true;
    if (take("extend-inferior", s)) {
      o.extension = std::stod(s);
    }
    if (take("duration", s)) o.config.motion.duration_s = std::stod(s);
    if (take("scan-seconds", s)) o.config.motion.scan_s = std::stod(s);
    if (take("seed", s)) o.config.motion.seed = std::stoull(s);
    if (take("png-every", s)) o.png_every = std::max(1, std::stoi(s));
    if (take("probe-bracket", s)) {
      o.config.probe_bracket = std::stoi(s);
      if (o.config.probe_bracket < 1 || o.config.probe_bracket > 9) die("--probe-bracket must lie within 1-9 frames");
    }
    if (take("probe-bracket-stops", s)) {
      o.config.probe_bracket_stops = std::stod(s);
      if (!(o.config.probe_bracket_stops > 0 && o.config.probe_bracket_stops <= 8))
        die("--probe-bracket-stops must lie within 0-8 (exclusive of 0)");
    }
    if (take("distance", s)) {
      o.config.motion.distance_m = std::stod(s);
      if (!(o.config.motion.distance_m >= 0.4 && o.config.motion.distance_m <= 3.5))
        die("--distance must lie within 0.4-3.5 m (the sensor's range)");
      if (o.config.motion.script == "distance" || !o.config.trajectory_path.empty())
        die("--distance has no effect with --script distance or --trajectory");
    }
  } catch (const std::exception&) {
    die("a numeric option has a non-numeric value");
  }
  take("realism", o.realism);
  try {
    applyRealism(o.realism, o.config);
  } catch (const std::exception& e) {
    die(e.what());
  }
  RealismParams& real = o.config.realism;
  if (take("body", s)) real.body = true;
  if (take("no-body", s)) real.body = false;
  if (take("auto-exposure", s)) real.auto_exposure = true;
  if (take("no-auto-exposure", s)) real.auto_exposure = false;
  try {
    if (take("fixed-noise", s)) {
      const std::vector<double> f = s == "none" ? std::vector<double>{0, 0} : parseList(s);
      if (f.size() != 2 || f[0] < 0 || f[1] < 0 || f[0] + f[1] > 0.9)
        die("--fixed-noise takes two shares F,B >= 0 with F + B <= 0.9, or none");
      o.config.noise.fixed_pattern_share = f[0];
      o.config.noise.banding_share = f[1];
    }
    if (take("distortion", s)) {
      const std::vector<double> d = s == "none" ? std::vector<double>{0, 0} : parseList(s);
      if (d.size() != 2 && d.size() != 4 && d.size() != 5)
        die("--distortion takes k1,k2 or k1,k2,p1,p2 or k1,k2,p1,p2,k3");
      o.config.camera.D = {{0, 0, 0, 0, 0}};
      std::copy(d.begin(), d.end(), o.config.camera.D.begin());
    }
    if (take("time-offset-ms", s)) {
      real.colour_time_offset_s = std::stod(s) / 1000.0;
      if (std::abs(real.colour_time_offset_s) > 0.016) die("--time-offset-ms must lie within +-16 ms (half a frame)");
    }
  } catch (const std::invalid_argument&) {
    die("a numeric option has a non-numeric value");
  }
  o.config.noise.pattern_seed = o.config.motion.seed;
  if (!values.empty()) die("unknown option --" + values.begin()->first + "\n" + kUsage);
  if (o.out.empty()) die(std::string("--out is required\n") + kUsage);
  if (o.config.trajectory_path.empty() && !isKnownScript(o.config.motion.script) && o.config.motion.script != "wall")
    die("unknown script '" + o.config.motion.script +
        "' (scan, live, fast, occlusion, leave, still, scan_live, scan_occlusion, distance, wall)");

  RecordingConfig& c = o.config;
  if (o.volume.empty()) {
    const HeadPreset* p = findHeadPreset(o.head);
    if (!p) die("unknown head '" + o.head + "' (headsq, chris_t1) - or give --volume");
    c.volume_path = o.data + "/volumes/" + p->file;
    if (!o.iso_set) c.iso_value = p->iso;
    if (!o.axes_set) c.anatomy = p->anatomy;
  } else {
    c.volume_path = o.volume;
    o.head = o.volume.substr(o.volume.find_last_of('/') + 1);
  }
  if (o.extension >= 0) c.anatomy.inferior_extension_mm = o.extension;
  c.environment_path = o.probe.empty() ? o.data + "/probes/wells.hdr" : o.probe;
  if (o.face.empty()) o.face = o.data + "/faces/astronaut.png";
  c.face_photo_path = o.face == "none" ? "" : o.face;
  return o;
}

// ---- cache key: every input of the output ------------------------------------------------

std::string fileStamp(const std::string& path) {
  struct stat st {};
  if (path.empty() || stat(path.c_str(), &st) != 0) return path + ":missing";
  return path.substr(path.find_last_of('/') + 1) + ":" + std::to_string(st.st_size);
}

// FNV-1a of a file's bytes.
std::string fileHash(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::uint64_t h = 1469598103934665603ULL;
  char buf[1 << 16];
  while (in.read(buf, sizeof(buf)) || in.gcount() > 0) {
    for (std::streamsize i = 0; i < in.gcount(); ++i) h = (h ^ std::uint8_t(buf[i])) * 1099511628211ULL;
    if (!in) break;
  }
  char hex[17];
  std::snprintf(hex, sizeof(hex), "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

// The code that makes a recording: this binary (the simulator, rendering and lighting
// libraries are linked in statically) and the shared marvis_tracking library it loads.
std::string codeHash() {
  Dl_info info{};
  const std::string tracking =
      dladdr(reinterpret_cast<void*>(&marvis_tracking::cameraTfLayout), &info) && info.dli_fname ? info.dli_fname : "";
  return fileHash("/proc/self/exe") + " " + (tracking.empty() ? "-" : fileHash(tracking));
}

// The realism settings, one line: in the cache key and the sidecar.
std::string realismText(const Options& o) {
  const RecordingConfig& c = o.config;
  std::ostringstream t;
  t.precision(10);
  t << "realism: " << o.realism << "\nbody: " << (c.realism.body ? "true" : "false")
    << "\ndepth_fixed_pattern_share: " << c.noise.fixed_pattern_share
    << "\ndepth_banding_share: " << c.noise.banding_share << "\ndistortion_model: plumb_bob\ncamera_D: [";
  for (int i = 0; i < 5; ++i) t << (i ? ", " : "") << c.camera.D[i];
  t << "]\ncolour_time_offset_ms: " << c.realism.colour_time_offset_s * 1000.0
    << "\nauto_exposure: " << (c.realism.auto_exposure ? "true" : "false");
  return t.str();
}

std::string cacheKey(const Options& o) {
  const RecordingConfig& c = o.config;
  std::ostringstream k;
  k << "generator " << codeHash() << "\nvolume " << fileStamp(c.volume_path) << " iso " << c.iso_value << " anterior "
    << c.anatomy.anterior << " superior " << c.anatomy.superior << " extension " << c.anatomy.inferior_extension_mm
    << "\nprobe " << fileStamp(c.environment_path) << "\nface " << fileStamp(c.face_photo_path) << "\nscript "
    << c.motion.script << " trajectory " << fileStamp(c.trajectory_path) << " duration " << c.motion.duration_s
    << " scan " << c.motion.scan_s << " seed " << c.motion.seed << " noise " << c.noise.enabled << " distance "
    << c.motion.distance_m << " probe_bracket " << c.probe_bracket << " stops " << c.probe_bracket_stops << "\n"
    << realismText(o) << "\n";
  return k.str();
}

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// ---- ROS messages -------------------------------------------------------------------------

geometry_msgs::TransformStamped toTransform(const Eigen::Isometry3d& T, const std::string& parent,
                                            const std::string& child, const ros::Time& stamp) {
  geometry_msgs::TransformStamped m;
  m.header.stamp = stamp;
  m.header.frame_id = parent;
  m.child_frame_id = child;
  const Eigen::Quaterniond q(T.linear());
  m.transform.translation.x = T.translation().x();
  m.transform.translation.y = T.translation().y();
  m.transform.translation.z = T.translation().z();
  m.transform.rotation.x = q.x();
  m.transform.rotation.y = q.y();
  m.transform.rotation.z = q.z();
  m.transform.rotation.w = q.w();
  return m;
}

sensor_msgs::CameraInfo cameraInfo(int w, int h, double fx, double fy, double cx, double cy, const std::string& frame,
                                   const ros::Time& stamp, const std::array<double, 5>& D = {{0, 0, 0, 0, 0}}) {
  sensor_msgs::CameraInfo ci;
  ci.header.frame_id = frame;
  ci.header.stamp = stamp;
  ci.width = w;
  ci.height = h;
  ci.distortion_model = "plumb_bob";
  ci.D.assign(D.begin(), D.end());
  ci.K = {fx, 0, cx, 0, fy, cy, 0, 0, 1};
  ci.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  ci.P = {fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0};
  return ci;
}

sensor_msgs::ImagePtr image(const cv::Mat& m, const std::string& encoding, const std::string& frame,
                            const ros::Time& stamp) {
  std_msgs::Header h;
  h.frame_id = frame;
  h.stamp = stamp;
  return cv_bridge::CvImage(h, encoding, m).toImageMsg();
}

// Connection header of a latched topic, as tf_static is: rosbag play then delivers it to
// late subscribers too. A custom header must carry the type fields itself.
template <typename M>
boost::shared_ptr<ros::M_string> latchedHeader() {
  auto h = boost::make_shared<ros::M_string>();
  (*h)["type"] = ros::message_traits::DataType<M>::value();
  (*h)["md5sum"] = ros::message_traits::MD5Sum<M>::value();
  (*h)["message_definition"] = ros::message_traits::Definition<M>::value();
  (*h)["latching"] = "1";
  (*h)["callerid"] = "/generate_recording";
  return h;
}

void writeStatic(rosbag::Bag& bag, const RecordingGenerator& gen, const ros::Time& t0) {
  const Rig& rig = gen.rig();
  const Eigen::Matrix3d optical = bodyFromOptical();
  auto opticalOnly = [&]() {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = optical;
    return T;
  };
  Eigen::Isometry3d world_from_probe_link = rig.world_from_probe_optical;
  world_from_probe_link.linear() = rig.world_from_probe_optical.linear() * optical.transpose();
  tf2_msgs::TFMessage tf;
  tf.transforms = {
      toTransform(rig.world_from_camera_link, "world", "camera_link", t0),
      toTransform(world_from_probe_link, "world", "probe_camera_link", t0),
      toTransform(opticalOnly(), "probe_camera_link", "probe_camera_optical_frame", t0),
      toTransform(gen.head().headFromVolume(), "patient_head_gt", "medical_volume_gt", t0)};  // child in parent
  // The camera's own frames exactly as depth_capture publishes them.
  for (const marvis_tracking::StaticTransform& s : marvis_tracking::cameraTfLayout("camera"))
    tf.transforms.push_back(toTransform(toIsometry(s), s.parent, s.child, t0));
  bag.write("/tf_static", t0, tf, latchedHeader<tf2_msgs::TFMessage>());
}

// The colour camera's rectifier: the background and the occluder masks are given in the
// rectified image, as the compositor sees the colour image.
marvis_tracking::Rectifier colourRectifier(const LensCamera& cam) {
  auto r = marvis_tracking::Rectifier::create(marvis_tracking::calibrationOf(cameraInfo(
      cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy, "camera_rgb_optical_frame", ros::Time(), cam.D)));
  if (!r) throw std::runtime_error("the colour camera cannot be rectified: " + r.error());
  return r.value();
}

// What BackgroundCapture would have published before the patient sat down: the empty room,
// rectified, averaged (noise-free), latched. Not ground truth: the compositor reads it.
void writeBackground(rosbag::Bag& bag, const cv::Mat& background_rect, const ros::Time& t0) {
  bag.write("/marvis/background/image", t0, image(background_rect, "rgb8", "camera_rgb_optical_frame", t0),
            latchedHeader<sensor_msgs::Image>());
}

void writeSidecar(const std::string& path, const Options& o, const RecordingGenerator& gen) {
  std::ofstream y(path);
  const RecordingConfig& c = o.config;
  y << "# generate_recording: what this bag was made from and its fixed ground truth\n";
  y << "head: " << o.head << "\nvolume: " << c.volume_path << "\niso_value: " << c.iso_value
    << "\nscript: " << (c.trajectory_path.empty() ? c.motion.script : "file:" + c.trajectory_path)
    << (c.motion.script == "scan_live" || c.motion.script == "scan_occlusion"
            ? "\nscan_seconds: " + std::to_string(c.motion.scan_s)
            : std::string())
    << "\nseed: " << c.motion.seed << "\nframes: " << gen.frameCount() << "\nfps: " << c.motion.fps
    << "\nenvironment: " << c.environment_path << "\nface_photo: " << c.face_photo_path
    << "\ndepth_noise: " << (c.noise.enabled ? "kinect_v1_nguyen2012" : "none")
    << "\nexposure: " << gen.lighting().exposure << "\nprobe_exposure: " << gen.probeExposure()
    << "\nprobe_bracket: " << c.probe_bracket << "\nprobe_bracket_stops: " << c.probe_bracket_stops
    << "\ndistance_m: " << c.motion.distance_m << "\n"
    << realismText(o) << "\nprobe_ball: {cx: " << gen.probeView().centre.x() << ", cy: " << gen.probeView().centre.y()
    << ", radius_px: " << gen.probeView().radius_px << "}\n";
  y << "# pose of the volume's physical frame (LPS, metres) in patient_head_gt, row-major 4x4\n";
  y << "head_from_volume: [";
  const Eigen::Matrix4d M = gen.head().headFromVolume().matrix();
  for (int i = 0; i < 16; ++i) y << (i ? ", " : "") << M(i / 4, i % 4);
  y << "]\nsh_world_rgb: [";  // exact SH of the environment, in the world frame
  for (int i = 0; i < 9; ++i) {
    const Eigen::Vector3d& s = gen.lighting().sh_world.rgb[i];
    y << (i ? ", " : "") << "[" << s.x() << ", " << s.y() << ", " << s.z() << "]";
  }
  y << "]\n";
}

// The wall script: what a user records to calibrate the depth sensor's fixed pattern (the
// same sensor, noise and pattern as every recording of this seed), depth and camera_info alone.
void writeWallRecording(const Options& o, const ros::Time& t0) {
  const RecordingConfig& c = o.config;
  const LensCamera& cam = c.camera;
  const double duration = c.motion.duration_s > 0 ? c.motion.duration_s : 12.0;
  const int frames = std::max(1, int(std::lround(duration * c.motion.fps)));
  const cv::Mat pattern = fixedNoisePattern(cv::Size(cam.width, cam.height), c.noise);
  rosbag::Bag bag;
  bag.open(o.out, rosbag::bagmode::Write);
  bag.setCompression(rosbag::compression::LZ4);
  const std::string frame = "camera_rgb_optical_frame";
  cv::Mat clean, cos_incidence;
  for (int i = 0; i < frames; ++i) {
    const double t = i / c.motion.fps;
    renderWall(cam, wallCalibrationView(t, duration), clean, cos_incidence);
    KinectNoiseModel noise(c.noise, c.motion.seed * 1000003ULL + std::uint64_t(i) * 7919ULL + 1, pattern);
    const ros::Time stamp = t0 + ros::Duration(t);
    bag.write("/camera/depth_registered/image_raw", stamp, image(noise.apply(clean, cos_incidence), "16UC1", frame, stamp));
    bag.write("/camera/depth_registered/camera_info", stamp,
              cameraInfo(cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy, frame, stamp, cam.D));
    if ((i + 1) % 60 == 0 || i + 1 == frames)
      std::cout << "generate_recording: " << o.out << ": wall frame " << i + 1 << "/" << frames << "\n" << std::flush;
  }
  bag.close();
}

}  // namespace

int main(int argc, char** argv) {
  Options o = parse(argc, argv);
  const std::string key_path = o.out + ".key";
  std::string key;
  try {
    key = cacheKey(o);
    std::ifstream bag_exists(o.out);
    if (o.if_changed && bag_exists && slurp(key_path) == key) {
      std::cout << "generate_recording: " << o.out << " is up to date\n";
      return 0;
    }
    const auto start = std::chrono::steady_clock::now();
    std::remove(key_path.c_str());  // an interrupted run must not look finished
    if (o.config.motion.script == "wall") {
      writeWallRecording(o, ros::Time(1700000000, 0));
      std::ofstream(key_path) << key;
      std::printf("generate_recording: wrote %s (a flat wall, %.1f s to make)\n", o.out.c_str(),
                  std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
      return 0;
    }
    RecordingGenerator gen(o.config);

    rosbag::Bag bag;
    bag.open(o.out, rosbag::bagmode::Write);
    bag.setCompression(rosbag::compression::LZ4);
    const ros::Time t0(1700000000, 0);
    writeStatic(bag, gen, t0);
    const marvis_tracking::Rectifier rectifier = colourRectifier(o.config.camera);
    const bool occlusionScript = o.config.motion.script == "occlusion" || o.config.motion.script == "scan_occlusion";
    const std::string stem =
        o.out.substr(0, o.out.size() - (o.out.size() > 4 && o.out.substr(o.out.size() - 4) == ".bag" ? 4 : 0));
    const std::string occluder_dir = stem + "_occluder";  // one PNG per frame, of the colour image
    if (occlusionScript) ::mkdir(occluder_dir.c_str(), 0755);
    const cv::Mat background_rect = rectifier.rectifyColour(gen.background());
    writeBackground(bag, background_rect, t0);

    const LensCamera& cam = o.config.camera;
    const std::string rgb_frame = "camera_rgb_optical_frame";
    const auto& pv = gen.probeView();
    // Telecentric probe camera: the focal length maps the 5 cm ball to its pixel radius at 1 m.
    const double probe_f = pv.radius_px / 0.05;
    marvis_msgs::ExposureBracket bracket;
    for (std::size_t i = 0; i < gen.frameCount(); ++i) {
      const GeneratedFrame f = gen.frame(i);
      const ros::Time stamp = t0 + ros::Duration(f.time);
      const ros::Time rgb_stamp = t0 + ros::Duration(f.rgb_time);  // the colour's own instant
      bag.write("/camera/rgb/image_raw", rgb_stamp, image(f.rgb, "rgb8", rgb_frame, rgb_stamp));
      bag.write("/camera/rgb/camera_info", rgb_stamp,
                cameraInfo(cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy, rgb_frame, rgb_stamp, cam.D));
      bag.write("/camera/depth_registered/image_raw", stamp, image(f.depth_mm, "16UC1", rgb_frame, stamp));
      bag.write("/camera/depth_registered/camera_info", stamp,
                cameraInfo(cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy, rgb_frame, stamp, cam.D));
      const sensor_msgs::ImagePtr probe = image(f.probe_rgb, "rgb8", "probe_camera_optical_frame", stamp);
      bag.write("/probe_camera/image_raw", stamp, probe);
      if (o.config.probe_bracket > 1) {  // as ProbeCamera publishes a cycle
        if (i % o.config.probe_bracket == 0) bracket = marvis_msgs::ExposureBracket();
        bracket.images.push_back(*probe);
        bracket.exposures.push_back(f.probe_exposure);
        if ((i + 1) % o.config.probe_bracket == 0) {
          bracket.header = probe->header;
          bag.write("/probe_camera/bracket", stamp, bracket);
        }
      }
      bag.write("/probe_camera/camera_info", stamp,
                cameraInfo(pv.image_size.width, pv.image_size.height, probe_f, probe_f, pv.centre.x(), pv.centre.y(),
                           "probe_camera_optical_frame", stamp));
      tf2_msgs::TFMessage tf;
      tf.transforms.push_back(toTransform(f.camera_from_head, rgb_frame, "patient_head_gt", stamp));
      bag.write("/tf", stamp, tf);
      geometry_msgs::PoseStamped pose;
      pose.header = tf.transforms[0].header;
      pose.pose.position.x = f.camera_from_head.translation().x();
      pose.pose.position.y = f.camera_from_head.translation().y();
      pose.pose.position.z = f.camera_from_head.translation().z();
      pose.pose.orientation = tf.transforms[0].transform.rotation;
      bag.write("/marvis/ground_truth/head_pose", stamp, pose);
      // Scoring only (issue 13): where the hand is in the rectified colour image (in front of
      // all else; a scorer intersects it with where the volume is drawn).
      const cv::Mat occluder = rectifier.rectifyColour(f.occluder_rgb, true);
      if (occlusionScript) {
        bag.write("/marvis/ground_truth/occluder_mask", rgb_stamp, image(occluder, "mono8", rgb_frame, rgb_stamp));
        char name[64];
        std::snprintf(name, sizeof(name), "/frame_%04zu.png", i);
        cv::imwrite(occluder_dir + name, occluder);
      }
      if (!o.png_dir.empty() && i % o.png_every == 0) {
        char name[64];
        std::snprintf(name, sizeof(name), "/frame_%04zu", i);
        cv::Mat bgr;
        cv::cvtColor(f.rgb, bgr, cv::COLOR_RGB2BGR);
        cv::imwrite(o.png_dir + name + "_rgb.png", bgr);
        cv::imwrite(o.png_dir + name + "_depth.png", f.depth_mm);
        cv::cvtColor(f.probe_rgb, bgr, cv::COLOR_RGB2BGR);
        cv::imwrite(o.png_dir + name + "_probe.png", bgr);
        if (occlusionScript) cv::imwrite(o.png_dir + name + "_occluder.png", occluder);
      }
      if ((i + 1) % 60 == 0 || i + 1 == gen.frameCount())
        std::cout << "generate_recording: " << o.out << ": frame " << i + 1 << "/" << gen.frameCount() << "\n"
                  << std::flush;
    }
    bag.close();

    cv::Mat bgr;
    cv::cvtColor(background_rect, bgr, cv::COLOR_RGB2BGR);
    cv::imwrite(stem + "_background.png", bgr);
    saveTrajectory(gen.trajectory(), stem + "_groundtruth.tum", t0.toSec());
    writeSidecar(stem + ".yaml", o, gen);
    std::ofstream(key_path) << key;
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("generate_recording: wrote %s (%zu frames, %.1f s of %s, %.1f s to make)\n", o.out.c_str(),
                gen.frameCount(), gen.frameCount() / o.config.motion.fps, o.head.c_str(), secs);
  } catch (const std::exception& e) {
    die(e.what());
  }
  return 0;
}
