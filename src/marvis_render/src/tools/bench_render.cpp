// bench_render (make bench-render): ms per 640x480 frame for every mode and option, on
// chris_t1 (188x256x190) and a 256^3 resampling of it, at a fixed frontal pose, and VTK's CPU
// ray caster on the same volume, camera, transfer function and sample distance in the same
// run. Writes JSON (--out) and prints a table. Needs an X display for VTK (xvfb-run).
#include "marvis_render/render_setup.hpp"
#include "marvis_render/volume_io.hpp"
#include "marvis_render/vtk_reference.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>

using namespace marvis_render;

namespace {

struct Case {
  std::string name, mode;
  void (*tweak)(RenderOptions&);
};

const std::vector<Case>& cases() {
  static const std::vector<Case> c{
      {"dvr", "dvr", [](RenderOptions&) {}},
      {"mip", "mip", [](RenderOptions&) {}},
      {"iso", "iso", [](RenderOptions&) {}},
      {"preint", "preint", [](RenderOptions&) {}},
      {"lit", "lit", [](RenderOptions&) {}},
      {"preint_lit", "preint_lit", [](RenderOptions&) {}},
      {"cpvr", "cpvr", [](RenderOptions&) {}},
      {"dvr_tricubic", "dvr", [](RenderOptions& o) { o.tricubic = true; }},
      {"dvr_jitter", "dvr", [](RenderOptions& o) { o.jitter = true; }},
      {"dvr_adaptive", "dvr", [](RenderOptions& o) { o.adaptive = true; }},
      {"dvr_no_ess", "dvr", [](RenderOptions& o) { o.empty_space_skipping = false; }},
      {"dvr_no_ert", "dvr", [](RenderOptions& o) { o.early_termination = false; }},
      {"dvr_no_ess_no_ert", "dvr", [](RenderOptions& o) { o.empty_space_skipping = o.early_termination = false; }},
      {"lit_central_differences", "lit", [](RenderOptions& o) { o.central_differences = true; }},
      {"lit_tricubic", "lit", [](RenderOptions& o) { o.tricubic = true; }},
      {"dvr_clip_box", "dvr",
       [](RenderOptions& o) {
         o.clip_box = true;
         o.clip_min = Eigen::Vector3d(0.5, 0, 0);
       }},
      {"dvr_clip_plane_occlusion", "dvr",
       [](RenderOptions& o) {
         o.clip_planes.push_back({Eigen::Vector3d(0, 1, 0), 0.0});  // keep posterior of y = 0 (LPS mm)
         o.occlude_clipped_interior = true;
       }},
  };
  return c;
}

double medianMs(RayCaster& caster, const PinholeCamera& cam, const Eigen::Isometry3d& pose, const RenderOptions& o,
                int frames, RenderResult& result) {
  caster.render(cam, pose, o, result);  // tables
  std::vector<double> ms;
  for (int i = 0; i < frames; ++i) {
    RenderOptions frame = o;
    frame.jitter_seed = std::uint32_t(i);
    const auto t0 = std::chrono::steady_clock::now();
    caster.render(cam, pose, frame, result);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

cv::Mat over(const RenderResult& r, const cv::Vec3b& bg) {
  cv::Mat base(r.rgba.size(), CV_8UC3, cv::Scalar(bg[0], bg[1], bg[2])), out;
  blendOver(r.rgba, base, out);
  return out;
}

cv::Rect coverage(const RenderResult& r) {
  cv::Mat alpha;
  cv::extractChannel(r.rgba, alpha, 3);
  return cv::boundingRect(alpha > 0.01);
}

}  // namespace

int main(int argc, char** argv) {
  std::string data = "../shared/data", out = "build/bench/render.json",
              presets = marvis_render::defaultPresetsDir(MARVIS_RENDER_PRESETS), images;
  std::string only;  // comma-separated case names (profiling); VTK is skipped then
  int frames = 9, vtk_frames = 3;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--data")
      data = argv[i + 1];
    else if (a == "--out")
      out = argv[i + 1];
    else if (a == "--frames")
      frames = std::atoi(argv[i + 1]);
    else if (a == "--vtk-frames")
      vtk_frames = std::atoi(argv[i + 1]);
    else if (a == "--images")
      images = argv[i + 1];
    else if (a == "--only")
      only = argv[i + 1];
    else {
      std::cerr << "usage: bench_render [--data DIR] [--out FILE] [--frames N] [--vtk-frames N] [--images DIR] [--only "
                   "CASE,...]\n";
      return 2;
    }
  }
  try {
    const Volume chris = readVolume(data + "/volumes/chris_t1.nii.gz");
    const Volume chris256 = resampled(chris, Eigen::Vector3i(256, 256, 256));
    const TransferFunction tf = readTransferFunction(presetFile(presets, "mr_skin"));
    const PinholeCamera cam{640, 480, 525, 525, 319.5, 239.5};
    HeadView view;
    view.distance_m = 0.40;
    const cv::Vec3b bg(0, 0, 0);
    std::ostringstream json;
    json << "{\n  \"camera\": {\"width\": 640, \"height\": 480, \"fx\": 525},\n  \"step_mm\": 1.0,\n  \"threads\": 2,\n"
         << "  \"frames_per_case\": " << frames << ",\n  \"volumes\": {\n";
    double summary_dvr = 0, summary_preint_lit = 0, summary_tricubic = 0, summary_lit = 0, vtk_shaded = 0, vtk_ssim = 0;
    const std::vector<std::pair<std::string, const Volume*>> volumes{{"chris_t1", &chris}, {"chris_t1_256", &chris256}};
    for (std::size_t vi = 0; vi < volumes.size(); ++vi) {
      const Volume& vol = *volumes[vi].second;
      const Eigen::Isometry3d pose = cameraFromVolume(vol, view);
      RayCaster caster(vol);
      caster.setTransferFunction(tf);
      const TransferFunction abs_tf = tf.absolute(caster.minValue(), caster.maxValue());
      std::printf("%s (%dx%dx%d):\n", volumes[vi].first.c_str(), vol.size.x(), vol.size.y(), vol.size.z());
      json << "    \"" << volumes[vi].first << "\": {\n      \"size\": [" << vol.size.x() << ", " << vol.size.y()
           << ", " << vol.size.z() << "],\n      \"ms\": {\n";
      RenderResult result, dvr, lit;
      for (std::size_t ci = 0; ci < cases().size(); ++ci) {
        const Case& c = cases()[ci];
        if (!only.empty() && ("," + only + ",").find("," + c.name + ",") == std::string::npos) continue;
        RenderOptions o;
        applyModeName(c.mode, o);
        o.iso_value = float(abs_tf.iso);
        c.tweak(o);
        const double ms = medianMs(caster, cam, pose, o, frames, result);
        if (c.name == "dvr") dvr = {result.rgba.clone(), result.depth.clone()};  // result's buffers are reused
        if (c.name == "lit") lit = {result.rgba.clone(), result.depth.clone()};
        if (!images.empty())
          cv::imwrite(images + "/" + volumes[vi].first + "_" + c.name + ".png", [&] {
            cv::Mat bgr;
            cv::cvtColor(over(result, cv::Vec3b(40, 40, 60)), bgr, cv::COLOR_RGB2BGR);
            return bgr;
          }());
        std::printf("  %-26s %8.2f ms\n", c.name.c_str(), ms);
        json << "        \"" << c.name << "\": " << ms << (ci + 1 < cases().size() ? ",\n" : "\n");
        if (vi == 1 && c.name == "dvr") summary_dvr = ms;
        if (vi == 1 && c.name == "preint_lit") summary_preint_lit = ms;
        if (vi == 1 && c.name == "dvr_tricubic") summary_tricubic = ms;
        if (vi == 1 && c.name == "lit") summary_lit = ms;
      }
      if (!only.empty()) continue;
      const cv::Rect covered = coverage(dvr);
      // VTK on the same volume, camera, transfer function and sample distance.
      const Material m;
      const VtkReferenceResult vtk_plain = renderWithVtk(vol, abs_tf, cam, pose, 1.0, false, m, bg, vtk_frames);
      const VtkReferenceResult vtk_lit = renderWithVtk(vol, abs_tf, cam, pose, 1.0, true, m, bg, vtk_frames);
      const double s_plain = ssim(over(dvr, bg), vtk_plain.rgb), s_lit = ssim(over(lit, bg), vtk_lit.rgb);
      if (!images.empty()) {
        cv::Mat bgr;
        cv::cvtColor(vtk_plain.rgb, bgr, cv::COLOR_RGB2BGR);
        cv::imwrite(images + "/" + volumes[vi].first + "_vtk_dvr.png", bgr);
        cv::cvtColor(vtk_lit.rgb, bgr, cv::COLOR_RGB2BGR);
        cv::imwrite(images + "/" + volumes[vi].first + "_vtk_shaded_dvr.png", bgr);
      }
      std::printf(
          "  head covers %d x %d pixels\n  VTK vtkFixedPointVolumeRayCastMapper: DVR %.1f ms, shaded DVR %.1f ms;"
          " SSIM ours vs VTK: DVR %.4f, shaded %.4f\n",
          covered.width, covered.height, vtk_plain.ms_per_frame, vtk_lit.ms_per_frame, s_plain, s_lit);
      json << "      },\n      \"head_pixels\": [" << covered.width << ", " << covered.height << "],\n"
           << "      \"vtk_dvr_ms\": " << vtk_plain.ms_per_frame
           << ",\n      \"vtk_shaded_dvr_ms\": " << vtk_lit.ms_per_frame << ",\n      \"ssim_dvr_vs_vtk\": " << s_plain
           << ",\n      \"ssim_shaded_dvr_vs_vtk\": " << s_lit << "\n    }" << (vi + 1 < volumes.size() ? ",\n" : "\n");
      if (vi == 1) {
        vtk_shaded = vtk_lit.ms_per_frame;
        vtk_ssim = s_plain;
      }
    }
    const double speedup = summary_lit > 0 ? vtk_shaded / summary_lit : 0;
    std::printf(
        "256^3 head: DVR %.2f ms, DVR + pre-integrated TF + lighting %.2f ms, tri-cubic %.2f ms;\n"
        "shaded DVR ours %.2f ms vs VTK %.2f ms: %.1fx faster; SSIM vs VTK (DVR) %.4f\n",
        summary_dvr, summary_preint_lit, summary_tricubic, summary_lit, vtk_shaded, speedup, vtk_ssim);
    json << "  },\n  \"summary\": {\"dvr_ms\": " << summary_dvr << ", \"dvr_tf_li_ms\": " << summary_preint_lit
         << ", \"tricubic_ms\": " << summary_tricubic << ", \"shaded_dvr_ms\": " << summary_lit
         << ", \"vtk_shaded_dvr_ms\": " << vtk_shaded << ", \"speedup_vs_vtk\": " << speedup
         << ", \"ssim_vs_vtk\": " << vtk_ssim << "}\n}\n";
    if (!only.empty()) return 0;  // a partial run writes no figures
    std::ofstream(out) << json.str();
    std::printf("wrote %s\n", out.c_str());
  } catch (const std::exception& e) {
    std::cerr << "bench_render: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
