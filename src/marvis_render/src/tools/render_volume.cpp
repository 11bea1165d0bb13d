// marvis_render_volume: volume + mode + preset + pose + size -> PNG (see --help).
#include "marvis_render/render_setup.hpp"
#include "marvis_render/volume_io.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <map>
#include <sstream>

using namespace marvis_render;

namespace {

const char* kUsage = R"(usage: marvis_render_volume --volume PATH --out FILE.png [options]
  --volume PATH        DICOM series folder, .nii/.nii.gz, .nrrd/.nhdr, .mha/.mhd
  --series-uid UID     the DICOM folder's series to read (default: the one with most slices)
  --value-offset V     added to every voxel (headsq stores HU + 1000: use -1000)
  --mode NAME          dvr | mip | iso | preint | lit | preint_lit | cpvr   (default dvr)
  --preset NAME|FILE   transfer function: ct_skin, ct_bone, ct_soft_tissue, mr_skin, mr_brain or a .tf file
  --presets DIR        where the presets live (default: the package's transfer_functions/)
  --size WxH           image size (default 640x480); fx = fy = 525 * W / 640, centred
  --distance M         camera distance to the volume centre in metres (default 0.45)
  --yaw DEG --pitch DEG  turn the view about the patient's superior / left axis
  --anterior AX --superior AX   the face's and the crown's physical direction (default -y, +z)
  --step MM            sample distance (default 1.0)
  --iso V              iso-value (default: the preset's)
  --kappa-t K --kappa-s K   context-preserving parameters (default 1.5, 0.6)
  --tricubic --jitter --adaptive --no-ess --no-ert --central-differences
  --clip-box x0 y0 z0 x1 y1 z1   keep this part of the index box (fractions 0..1)
  --clip-plane nx ny nz d        keep n . x + d >= 0 (physical mm); repeatable
  --occlude            Algorithm 5: discard rays whose first opaque hit was clipped away
  --background R,G,B   composite over this colour instead of writing alpha
  --threads N          (default 2)
  --depth FILE.png     also write the depth map (16-bit, 0.1 mm)
)";

[[noreturn]] void usageError(const std::string& what) {
  std::cerr << "marvis_render_volume: " << what << "\n" << kUsage;
  std::exit(2);
}

double number(const char* text, const char* option) {
  char* end = nullptr;
  const double v = std::strtod(text, &end);
  if (!end || *end) usageError(std::string(option) + " needs a number, not '" + text + "'");
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  std::string volume_path, out, depth_out,
      mode = "dvr", preset, presets = marvis_render::defaultPresetsDir(MARVIS_RENDER_PRESETS), background;
  marvis_render::VolumeReadOptions read_options;
  double value_offset = 0;
  bool iso_given = false;
  PinholeCamera camera{640, 480, 525, 525, 319.5, 239.5};  // --size scales it
  HeadView view;
  RenderOptions options;
  std::vector<ClipPlane> planes;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> const char* {
      if (i + 1 >= argc) usageError(a + " needs a value");
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      std::cout << kUsage;
      return 0;
    } else if (a == "--volume")
      volume_path = next();
    else if (a == "--series-uid")
      read_options.series_uid = next();
    else if (a == "--out")
      out = next();
    else if (a == "--depth")
      depth_out = next();
    else if (a == "--value-offset")
      value_offset = number(next(), "--value-offset");
    else if (a == "--mode")
      mode = next();
    else if (a == "--preset")
      preset = next();
    else if (a == "--presets")
      presets = next();
    else if (a == "--size") {
      const std::string s = next();
      if (std::sscanf(s.c_str(), "%dx%d", &camera.width, &camera.height) != 2 || camera.width < 1 || camera.height < 1)
        usageError("--size needs WxH");
    } else if (a == "--distance")
      view.distance_m = number(next(), "--distance");
    else if (a == "--yaw")
      view.yaw_deg = number(next(), "--yaw");
    else if (a == "--pitch")
      view.pitch_deg = number(next(), "--pitch");
    else if (a == "--anterior") {
      try {
        view.anterior = axisFromName(next());
      } catch (const std::exception& e) {
        usageError(e.what());
      }
    } else if (a == "--superior") {
      try {
        view.superior = axisFromName(next());
      } catch (const std::exception& e) {
        usageError(e.what());
      }
    } else if (a == "--step")
      options.step_mm = number(next(), "--step");
    else if (a == "--iso") {
      options.iso_value = float(number(next(), "--iso"));
      iso_given = true;
    } else if (a == "--kappa-t")
      options.kappa_t = float(number(next(), "--kappa-t"));
    else if (a == "--kappa-s")
      options.kappa_s = float(number(next(), "--kappa-s"));
    else if (a == "--tricubic")
      options.tricubic = true;
    else if (a == "--jitter")
      options.jitter = true;
    else if (a == "--adaptive")
      options.adaptive = true;
    else if (a == "--no-ess")
      options.empty_space_skipping = false;
    else if (a == "--no-ert")
      options.early_termination = false;
    else if (a == "--central-differences")
      options.central_differences = true;
    else if (a == "--occlude")
      options.occlude_clipped_interior = true;
    else if (a == "--threads")
      options.threads = int(number(next(), "--threads"));
    else if (a == "--background")
      background = next();
    else if (a == "--clip-box") {
      options.clip_box = true;
      for (int c = 0; c < 3; ++c) options.clip_min[c] = number(next(), "--clip-box");
      for (int c = 0; c < 3; ++c) options.clip_max[c] = number(next(), "--clip-box");
    } else if (a == "--clip-plane") {
      ClipPlane p;
      for (int c = 0; c < 3; ++c) p.normal[c] = number(next(), "--clip-plane");
      p.offset = number(next(), "--clip-plane");
      options.clip_planes.push_back(p);
    } else
      usageError("unknown option " + a);
  }
  if (volume_path.empty() || out.empty()) usageError("--volume and --out are required");
  camera.fx = camera.fy = 525.0 * camera.width / 640.0;
  camera.cx = (camera.width - 1) / 2.0;
  camera.cy = (camera.height - 1) / 2.0;
  try {
    applyModeName(mode, options);
    Volume volume = readVolume(volume_path, read_options);
    if (value_offset != 0)
      for (float& v : volume.data) v += float(value_offset);
    if (preset.empty()) preset = defaultPreset(volume);
    const TransferFunction tf = readTransferFunction(presetFile(presets, preset));
    RayCaster caster(volume);
    caster.setTransferFunction(tf);
    if (!iso_given) options.iso_value = float(tf.absolute(caster.minValue(), caster.maxValue()).iso);
    RenderResult result;
    const auto start = std::chrono::steady_clock::now();
    caster.render(camera, cameraFromVolume(volume, view), options, result);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    cv::Mat image = toRgba8(result.rgba), bgr;
    if (!background.empty()) {
      int r = 0, g = 0, b = 0;
      if (std::sscanf(background.c_str(), "%d,%d,%d", &r, &g, &b) != 3) usageError("--background needs R,G,B");
      cv::Mat bg(camera.height, camera.width, CV_8UC3, cv::Scalar(r, g, b)), blended;
      blendOver(result.rgba, bg, blended);
      cv::cvtColor(blended, bgr, cv::COLOR_RGB2BGR);
    } else {
      cv::cvtColor(image, bgr, cv::COLOR_RGBA2BGRA);
    }
    if (!cv::imwrite(out, bgr)) throw std::runtime_error("cannot write " + out);
    if (!depth_out.empty()) {
      cv::Mat depth16(result.depth.size(), CV_16UC1);
      for (int v = 0; v < depth16.rows; ++v)
        for (int u = 0; u < depth16.cols; ++u) {
          const float d = result.depth.at<float>(v, u);
          depth16.at<uint16_t>(v, u) = std::isnan(d) ? 0 : cv::saturate_cast<uint16_t>(d * 1e4);
        }
      if (!cv::imwrite(depth_out, depth16)) throw std::runtime_error("cannot write " + depth_out);
    }
    std::printf("%s: %s, %s, %dx%d, %.1f ms (first frame, tables included)\n", out.c_str(), mode.c_str(),
                tf.name.c_str(), camera.width, camera.height, ms);
  } catch (const std::exception& e) {
    std::cerr << "marvis_render_volume: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
