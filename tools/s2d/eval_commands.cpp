#include "s2d/eval_commands.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli/arg_parser.hpp"
#include "s2d/command_support.hpp"
#include "s2d/drivers/lidar/recorded_scans.hpp"
#include "s2d/kernels/kernel_table.hpp"
#include "s2d/runtime/perception/perception_model.hpp"
#include "s2d/sim_harness/perception_eval.hpp"
#include "s2d/sim_harness/render.hpp"

namespace s2d::tools {
namespace {

constexpr const char* kProgram = "s2d eval perception";

// "0.2,0.2" -> sigma_p 0.2 m, sigma_r 0.2 deg.
bool parse_pose_noise(const std::string& text, sim::LocalisationNoise& out) {
  const auto comma = text.find(',');
  if (comma == std::string::npos) return false;
  double p = 0.0, r = 0.0;
  if (!parse_number(text.substr(0, comma), p) || !parse_number(text.substr(comma + 1), r)) return false;
  if (p < 0.0 || p > 10.0 || r < 0.0 || r > 30.0) return false;
  out = {p, r};
  return true;
}

void print_ap_row(std::FILE* out, const char* name, const std::array<double, 3>& ap, double composite, bool present,
                  std::uint64_t gt) {
  if (!present) {
    std::fprintf(out, "  %-12s %7s %7s %7s %9s   (no ground truth)\n", name, "-", "-", "-", "-");
    return;
  }
  std::fprintf(out, "  %-12s %7.3f %7.3f %7.3f %9.3f   %llu boxes\n", name, ap[0], ap[1], ap[2], composite,
               static_cast<unsigned long long>(gt));
}

void print_table(std::FILE* out, const sim::PerceptionEvalResult& r, const sim::PerceptionEvalConfig& config) {
  std::fprintf(out, "policy %s: %llu frames (%s)\n", std::string(sim::to_string(config.policy)).c_str(),
               static_cast<unsigned long long>(r.frames), r.routes.c_str());
  std::fprintf(out, "  %-12s %7s %7s %7s %9s\n", "AP", "@0.3", "@0.5", "@0.7", "composite");
  for (std::size_t c = 0; c < sim::kDetectionClassCount; ++c) {
    const sim::ClassAp& a = r.all.classes[c];
    print_ap_row(out, std::string(sim::detection_class_name(static_cast<std::int32_t>(c))).c_str(), a.ap, a.composite,
                 a.present, r.all.counts[c].ground_truths);
  }
  std::uint64_t boxes = 0;
  for (const sim::ClassCounts& c : r.all.counts) boxes += c.ground_truths;
  print_ap_row(out, "class merge", r.all.merged.ap, r.all.merged.composite, r.all.merged.present, boxes);
  const sim::ClassAp& ego_vehicle = r.ego_visible.classes[0];
  if (ego_vehicle.present) {
    std::fprintf(out, "  vehicles the ego sees with >= 20 points: AP@0.5 %.3f (%llu boxes)\n", ego_vehicle.ap[1],
                 static_cast<unsigned long long>(r.ego_visible.counts[0].ground_truths));
  }
  if (r.occluded.merged.present) {
    std::fprintf(out, "  boxes hidden from the ego that another agent sees: composite AP %.3f, AP@0.3 %.3f\n",
                 r.occluded.merged.composite, r.occluded.merged.ap[0]);
  }
  const double bytes = r.bytes_per_frame();
  std::fprintf(
      out, "  sent: %.0f bytes/frame (log2 %.2f), %.2f %% of cells, %llu messages (%llu late), %.1f ms mean latency\n",
      bytes, bytes > 0.0 ? std::log2(bytes) : 0.0, 100.0 * r.cells_share(), static_cast<unsigned long long>(r.messages),
      static_cast<unsigned long long>(r.late_messages),
      r.messages + r.late_messages ? r.latency_ms_sum / static_cast<double>(r.messages + r.late_messages) : 0.0);
  std::fprintf(out, "  %.1f s wall, %.2f frames/s\n", r.wall_s,
               r.wall_s > 0.0 ? static_cast<double>(r.frames) / r.wall_s : 0.0);
}

namespace rp = runtime::perception;

sim::Rgb class_colour(std::int32_t cls) {
  const sim::Palette palette;
  return cls == 1 ? palette.bicycle : cls == 2 ? palette.pedestrian : palette.vehicle;
}

// The grid's box in the sensor frame, the scan's points and the detections, scores printed.
platform::Expected<void, platform::InitError> render_scan(const std::string& path,
                                                          std::span<const runtime::PointXYZI> points,
                                                          std::span<const kernels::Detection> detections,
                                                          const rp::PerceptionProfile& profile,
                                                          const std::string& title) {
  const kernels::PillarGrid& g = profile.grid;
  auto canvas = sim::Canvas::create({{g.x_min, g.y_min}, {g.x_max, g.y_max}}, 0.05);
  if (!canvas) return platform::unexpected(canvas.error());
  canvas->fill({24, 24, 28});
  std::vector<sim::Vec2> xy;
  xy.reserve(points.size());
  for (const runtime::PointXYZI& p : points) xy.push_back({p.x, p.y});
  canvas->draw_points(xy, {190, 190, 190});
  for (const kernels::Detection& d : detections) {
    sim::Box3 box;
    box.pose = {d.x, d.y, d.yaw};
    box.length = d.length;
    box.width = d.width;
    box.height = d.height;
    // Outlines, so the points inside stay visible; the heading as the box's axis from end to
    // end, because the detector gives the axis and not which end is the front (detection.hpp).
    const auto corners = box.corners();
    canvas->draw_polyline(corners, class_colour(d.cls), 0.08, true);
    const sim::Vec2 axis[2] = {box.pose.to_parent({-0.5 * box.length, 0.0}), box.pose.to_parent({0.5 * box.length, 0.0})};
    canvas->draw_polyline(axis, class_colour(d.cls), 0.08);
    char score[16];
    std::snprintf(score, sizeof score, "%.2f", static_cast<double>(d.score));
    canvas->draw_text(canvas->to_pixel({static_cast<double>(d.x + 0.5F * d.length), static_cast<double>(d.y)}), score,
                      class_colour(d.cls), 0.4);
  }
  canvas->draw_circle({0.0, 0.0}, 0.6, sim::Palette{}.ego);
  canvas->draw_text({8.0, 22.0}, title, {255, 255, 255}, 0.6);
  return canvas->write_png(path);
}

}  // namespace

int eval_kitti(int argc, const char* const* argv) {
  constexpr const char* kKitti = "s2d eval kitti";
  std::vector<std::string> scans;
  std::string out_dir, json_path, weights_path = S2D_DEFAULT_PERCEPTION_WEIGHTS, height_text;
  ArgParser parser(
      kKitti,
      "Runs the perception model on recorded KITTI Velodyne scans (.bin) and draws each scan's points and\n"
      "detections as a BEV picture: the detector trained on the SIL's sweeps, on real ones.");
  parser.text_list("scans", "PATH", "a .bin scan or a directory of them (repeatable), required", &scans);
  parser.text("out", "DIR", "where the pictures go (created), required", &out_dir);
  parser.text("weights", "FILE", "perception weights (default: the committed runtime/models/perception_default)",
              &weights_path);
  parser.text("sensor-height", "M", "height of the scans' LiDAR above the ground (default 1.73: KITTI's HDL-64E)",
              &height_text);
  parser.text("json", "PATH", "write the detections as JSON ('-' for stdout)", &json_path);
  if (auto code = parser.parse(argc, argv)) return *code;
  if (scans.empty()) return usage_error(kKitti, "--scans PATH is required");
  if (out_dir.empty()) return usage_error(kKitti, "--out DIR is required");
  double sensor_height = 1.73;
  const NumberOption numbers[] = {{"sensor-height", &height_text, &sensor_height, 0.0, 10.0}};
  if (int code = check_numbers(kKitti, numbers, std::size(numbers))) return code;
  std::string problem;
  JsonSink sink;
  if (!sink.open(json_path, problem) || !ensure_directory(out_dir, problem)) return usage_error(kKitti, problem);

  const rp::PerceptionProfile& profile = rp::default_profile();
  auto arena = platform::Arena::create(rp::arena_bytes_for(profile) + (std::size_t{64} << 20));
  if (!arena) return usage_error(kKitti, arena.error().message);
  runtime::ReplayConfig replay;
  replay.loop = false;
  for (const std::string& s : scans) replay.paths.emplace_back(s);
  auto source = drivers::RecordedScans::load(replay, 200000, *arena);
  if (!source) return usage_error(kKitti, source.error().message);
  auto sweep = runtime::SweepBuffer::create(*arena, 200000);
  auto weights = runtime::SafetensorsFile::open(weights_path);
  if (!weights) return usage_error(kKitti, weights.error().message);
  auto model = rp::PerceptionModel::create(profile, *weights, kernels::kernel_table(kernels::best_variant()), *arena);
  if (!sweep || !model) return usage_error(kKitti, !sweep ? sweep.error().message : model.error().message);

  nlohmann::ordered_json report = {
      {"weights", weights_path}, {"sensor_height_m", sensor_height}, {"scans", nlohmann::ordered_json::array()}};
  std::vector<float> xyzi;
  for (const std::filesystem::path& file : (*source)->files()) {
    if (!(*source)->read_sweep(platform::TimePoint{}, *sweep).is_ok()) break;
    const auto points = sweep->points();
    xyzi.resize(points.size() * 4);
    std::memcpy(xyzi.data(), points.data(), points.size_bytes());
    rp::to_reference_height(xyzi, static_cast<float>(sensor_height), profile);
    if (auto st = model->encode(xyzi, points.size()); !st.is_ok()) return usage_error(kKitti, st.what());
    if (auto st = model->decode(model->features()); !st.is_ok()) return usage_error(kKitti, st.what());
    const auto detections = model->detections();
    std::array<int, 3> by_class{};
    nlohmann::ordered_json boxes = nlohmann::ordered_json::array();
    for (const kernels::Detection& d : detections) {
      ++by_class[static_cast<std::size_t>(std::clamp(d.cls, 0, 2))];
      boxes.push_back({{"class", std::string(sim::detection_class_name(d.cls))},
                       {"score", d.score},
                       {"x", d.x},
                       {"y", d.y},
                       {"yaw", d.yaw},
                       {"length", d.length},
                       {"width", d.width}});
    }
    const std::string picture = (std::filesystem::path(out_dir) / file.stem()).string() + ".png";
    char title[160];
    std::snprintf(title, sizeof title, "%s: %zu points, %d vehicles, %d bicycles, %d pedestrians", file.stem().c_str(),
                  points.size(), by_class[0], by_class[1], by_class[2]);
    if (auto ok = render_scan(picture, points, detections, profile, title); !ok)
      return usage_error(kKitti, ok.error().message);
    std::printf("%s -> %s\n", title, picture.c_str());
    report["scans"].push_back({{"file", file.string()},
                               {"points", points.size()},
                               {"pillars", model->pillar_stats().pillars},
                               {"picture", picture},
                               {"detections", boxes}});
  }
  if (!sink.write(report.dump(2))) return usage_error(kKitti, "cannot write " + json_path);
  return 0;
}

int eval_perception(int argc, const char* const* argv) {
  sim::PerceptionEvalConfig config;
  config.weights_path = S2D_DEFAULT_PERCEPTION_WEIGHTS;
  std::string policy = "none", scenario, json_path, latency, bandwidth, pose_noise, threshold;
  std::uint64_t every = static_cast<std::uint64_t>(config.every), town_seed = sim::kSilTownSeed;
  ArgParser parser(kProgram,
                   "Scores cooperative perception on the SIL routes: AP at IoU 0.3/0.5/0.7 per class on BEV boxes,\n"
                   "composite AP, class merge and the bytes each policy sends (docs/architecture.md, \"Perception\n"
                   "evaluation\").");
  parser.choice("policy", {"none", "max", "where2comm", "full"},
                "none (ego only), max (every cell, max fusion), where2comm (selected cells, attention), full\n"
                "(every cell, attention: the ideal-communication upper bound); default none",
                &policy);
  parser.integer("frames", "N", "frames to evaluate (default 100)", &config.frames, 1, 1000000);
  parser.integer("seed", "S", "seed of the routes (default 3; training uses 1 and 2)", &config.seed, 0, UINT64_MAX);
  parser.integer("town-seed", "N", "seed of the map (default 1)", &town_seed, 0, UINT64_MAX);
  parser.text("scenario", "NAME", "routes of this scenario only, seeds counting up (see s2d sil list)", &scenario);
  parser.integer("every", "N", "evaluate every N-th 0.1 s frame (default 5)", &every, 1, 1000);
  parser.text("latency-ms", "L", "fixed latency of every message instead of the DSRC channel model", &latency);
  parser.text("bandwidth-mhz", "B", "bandwidth b of the channel model and the byte budget (default 20)", &bandwidth);
  parser.text("pose-noise", "P,R", "localisation noise: position sigma in m, yaw sigma in degrees (default 0,0)",
              &pose_noise);
  parser.text("threshold", "T", "Where2Comm's p_thre (default 0.01)", &threshold);
  bool fused_boxes_only = false;
  parser.flag("no-refine", "keep the fused decoder's boxes (default: a supporter's own box where it sees better)",
              &fused_boxes_only);
  parser.text("weights", "FILE", "perception weights (default: the committed runtime/models/perception_default)",
              &config.weights_path);
  parser.text("dump-detections", "FILE",
              "write detections and ground truth per frame (format in detection_metrics.hpp)", &config.dump_path);
  parser.text("json", "PATH", "write the result as JSON ('-' for stdout)", &json_path);
  if (auto code = parser.parse(argc, argv)) return *code;

  config.policy = *sim::fusion_policy_by_name(policy);
  config.every = static_cast<int>(every);
  double latency_ms = 0.0, threshold_value = config.threshold;
  const NumberOption numbers[] = {{"latency-ms", &latency, &latency_ms, 0.0, 1000.0},
                                  {"bandwidth-mhz", &bandwidth, &config.bandwidth_mhz, 0.1, 100.0},
                                  {"threshold", &threshold, &threshold_value, 0.0, 1.0}};
  if (int code = check_numbers(kProgram, numbers, std::size(numbers))) return code;
  if (!latency.empty()) config.latency_ms = latency_ms;
  config.threshold = static_cast<float>(threshold_value);
  config.refine_boxes = !fused_boxes_only;
  if (!pose_noise.empty() && !parse_pose_noise(pose_noise, config.pose_noise)) {
    return usage_error(kProgram,
                       "--pose-noise: '" + pose_noise + "' is not P,R with P in [0, 10] m and R in [0, 30] deg");
  }
  if (!scenario.empty()) {
    config.scenario = sim::scenario_by_name(scenario);
    if (!config.scenario) return usage_error(kProgram, "unknown scenario '" + scenario + "' (see s2d sil list)");
  }
  JsonSink sink;
  std::string problem;
  if (!sink.open(json_path, problem)) return usage_error(kProgram, problem);
  const auto town = make_town(town_seed);
  if (!town) return 1;

  progress(0, static_cast<int>(config.frames), "");
  const auto on_progress = [](std::uint64_t done, std::uint64_t total, const std::string& route) {
    if (done % 10 == 0 || done == total) progress(static_cast<int>(done), static_cast<int>(total), route);
  };
  auto result = sim::evaluate_perception(town, config, on_progress);
  if (!result) {
    std::fprintf(stderr, "\n%s: %s\n", kProgram, result.error().message.c_str());
    return 1;
  }
  print_table(json_path == "-" ? stderr : stdout, *result, config);
  if (!sink.write(sim::perception_eval_json(*result, config))) {
    std::fprintf(stderr, "%s: cannot write %s\n", kProgram, json_path.c_str());
    return 1;
  }
  return 0;
}

}  // namespace s2d::tools
