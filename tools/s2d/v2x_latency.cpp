#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "cli/arg_parser.hpp"
#include "s2d/command_support.hpp"
#include "s2d/runtime/v2x/channel_model.hpp"
#include "s2d/v2x_commands.hpp"

namespace s2d::tools {

namespace {

using namespace s2d::runtime::v2x;

void write_json(std::FILE* out, const ChannelParams& p, std::size_t bytes, double distance, const LatencyTerms& t,
                bool mean) {
  std::fprintf(out,
               "{\"model\": \"%s\", \"values\": \"%s\", \"stage_times\": \"%s\", \"bytes\": %zu, \"distance_m\": %.6g, "
               "\"bandwidth_mhz\": %.6g, \"neighbours\": %u, \"bandwidth_per_agent_mhz\": %.6g,\n"
               " \"path_loss_db\": %.6f, \"noise_dbm\": %.6f, \"snr_db\": %.6f, \"spectral_efficiency\": %.6f,\n"
               " \"propagation_ms\": %.6f, \"network_ms\": %.6f, \"transmission_ms\": %.6f,\n"
               " \"extraction_ms\": %.6f, \"asynchrony_ms\": %.6f, \"decision_ms\": %.6f, \"queueing_ms\": %.6f, "
               "\"jitter_ms\": %.6f,\n"
               " \"overall_ms\": %.6f, \"emulated_delay_ms\": %.6f, \"steps\": %u, \"slot_byte_budget\": %zu, "
               "\"fits_budget\": %s}\n",
               link_model_name(p.model), mean ? "mean" : "sampled",
               p.stage_times == StageTimes::kMeasured ? "measured" : "paper", bytes, distance, p.bandwidth_mhz, p.neighbours,
               t.bandwidth_per_agent_mhz, t.path_loss_db, t.noise_dbm, t.snr_db, t.spectral_efficiency,
               t.propagation_ms, t.network_ms, t.transmission_ms, t.extraction_ms, t.asynchrony_ms, t.decision_ms,
               t.queueing_ms, t.jitter_ms, t.overall_ms, platform::to_ms(emulated_delay(t, p)),
               unsigned{prediction_steps(t.overall_ms, p, 6)}, slot_byte_budget(p),
               bytes <= slot_byte_budget(p) ? "true" : "false");
}

void write_table(std::FILE* out, const ChannelParams& p, std::size_t bytes, const LatencyTerms& t, bool mean) {
  std::fprintf(out, "%s, %zu B, b = %.3f MHz per agent (%s values)\n", link_model_name(p.model), bytes,
               t.bandwidth_per_agent_mhz, mean ? "mean" : "sampled");
  if (p.model == LinkModel::kDsrc) {
    std::fprintf(out, "  path loss %.3f dB, noise %.3f dBm, SNR %.3f dB, %.4f bit/s/Hz\n", t.path_loss_db,
                 t.noise_dbm, t.snr_db, t.spectral_efficiency);
  }
  const std::pair<const char*, double> rows[] = {
      {"propagation", t.propagation_ms}, {"network", t.network_ms},     {"transmission", t.transmission_ms},
      {"extraction", t.extraction_ms},   {"asynchrony", t.asynchrony_ms}, {"decision", t.decision_ms},
      {"queueing", t.queueing_ms},       {"jitter", t.jitter_ms},       {"overall", t.overall_ms}};
  for (const auto& [name, ms] : rows) std::fprintf(out, "  %-13s %10.3f ms\n", name, ms);
  std::fprintf(out, "  n = floor(overall / 100 ms) = %u; slot budget b x 50 ms = %zu B (%s)\n",
               unsigned{prediction_steps(t.overall_ms, p, 6)}, slot_byte_budget(p),
               bytes <= slot_byte_budget(p) ? "fits" : "does not fit");
}

}  // namespace

int v2x_latency(int argc, const char* const* argv) {
  const char* program = "s2d v2x latency";
  std::string model = "dsrc", bandwidth_text = "20", distance_text = "50", noise_text, cv2x_text = "100";
  std::string jitter_text = "0", json_path, measured_ext_text, measured_dm_text;
  std::uint64_t bytes = 0, neighbours = 1, seed = 1;
  bool mean = false;
  ArgParser parser(program,
                   "Prints each latency term of the paper's model (Section III-A) for one message: DSRC\n"
                   "propagation size / (b log2(1 + 10^(0.1 (23 - PL - noise)))), PL = 28 + 22 log10(d) +\n"
                   "20 log10(5.9); C-V2X fixed transmission latency; extraction U(40,50), asynchrony\n"
                   "U(-100,100), decision U(20,30), queueing U(0,50) ms, drawn with --seed or at their means.");
  parser.choice("model", {"dsrc", "cv2x"}, "link model (default dsrc)", &model);
  parser.text("bandwidth-mhz", "B", "bandwidth per agent before sharing, MHz (default 20)", &bandwidth_text);
  parser.integer("neighbours", "K", "communicable neighbours sharing B equally (default 1)", &neighbours, 1, 1000);
  parser.text("distance-m", "D", "distance between the two agents, m (default 50)", &distance_text);
  parser.integer("bytes", "N", "message size in bytes, required", &bytes, 1, 1ULL << 32);
  parser.text("noise-dbm", "X", "noise power, dBm (default: drawn from U(-110, -95))", &noise_text);
  parser.text("cv2x-latency-ms", "L", "C-V2X fixed transmission latency, 0..600 ms (default 100)", &cv2x_text);
  parser.text("jitter-ms", "S", "std-dev of the Gaussian receive-time jitter, ms (default 0)", &jitter_text);
  parser.text("measured-extraction-ms", "X",
              "use this measured extraction time instead of U(40, 50) (with --measured-decision-ms)",
              &measured_ext_text);
  parser.text("measured-decision-ms", "Y", "use this measured decision time instead of U(20, 30)", &measured_dm_text);
  parser.integer("seed", "S", "seed of the random terms (default 1)", &seed, 0, UINT64_MAX);
  parser.flag("mean", "print the distributions' means instead of one draw", &mean);
  parser.text("json", "PATH", "write the terms as JSON ('-' for stdout)", &json_path);
  if (auto code = parser.parse(argc, argv)) return *code;
  if (bytes == 0) {
    std::fprintf(stderr, "%s: --bytes N is required (see %s --help)\n", program, program);
    return kExitUsage;
  }
  ChannelParams p;
  p.model = model == "cv2x" ? LinkModel::kCv2x : LinkModel::kDsrc;
  p.neighbours = static_cast<std::uint32_t>(neighbours);
  double distance = 0.0, noise = 0.0, measured_ext = 0.0, measured_dm = 0.0;
  if (measured_ext_text.empty() != measured_dm_text.empty()) {
    std::fprintf(stderr, "%s: --measured-extraction-ms and --measured-decision-ms go together\n", program);
    return kExitUsage;
  }
  const NumberOption numbers[] = {{"bandwidth-mhz", &bandwidth_text, &p.bandwidth_mhz, 0.001, 1000.0},
                                  {"distance-m", &distance_text, &distance, 0.0, 1e5},
                                  {"noise-dbm", &noise_text, &noise, -200.0, 30.0},
                                  {"cv2x-latency-ms", &cv2x_text, &p.cv2x_latency_ms, 0.0, 600.0},
                                  {"jitter-ms", &jitter_text, &p.jitter_sigma_ms, 0.0, 1000.0},
                                  {"measured-extraction-ms", &measured_ext_text, &measured_ext, 0.0, 10000.0},
                                  {"measured-decision-ms", &measured_dm_text, &measured_dm, 0.0, 10000.0}};
  if (int code = check_numbers(program, numbers, std::size(numbers))) return code;
  MessageContext message;
  message.bytes = bytes;
  message.distance_m = distance;
  message.fixed_noise_dbm = noise_text.empty() ? nullptr : &noise;
  if (!measured_ext_text.empty()) {
    p.stage_times = StageTimes::kMeasured;
    message.measured_extraction_ms = measured_ext;
    message.measured_decision_ms = measured_dm;
  }
  ChannelRng rng(seed);
  const LatencyTerms t = mean ? expected_latency(p, message) : sample_latency(p, message, rng);
  if (json_path.empty()) {
    write_table(stdout, p, bytes, t, mean);
    return 0;
  }
  std::FILE* out = json_path == "-" ? stdout : std::fopen(json_path.c_str(), "w");
  if (out == nullptr) {
    std::fprintf(stderr, "%s: cannot write %s\n", program, json_path.c_str());
    return 1;
  }
  write_json(out, p, bytes, distance, t, mean);
  if (out != stdout) std::fclose(out);
  return 0;
}

}  // namespace s2d::tools
