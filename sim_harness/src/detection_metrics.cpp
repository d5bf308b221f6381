#include "s2d/sim_harness/detection_metrics.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <system_error>
#include <utility>

#include <nlohmann/json.hpp>

#include "s2d/sim_harness/actors.hpp"

namespace s2d::sim {

// One list of class names for the world, the dataset and this metric.
static_assert(kDetectionClassCount == kActorClassCount);

namespace {

using kernels::Detection;

bool known_class(std::int32_t cls) noexcept {
  return cls >= 0 && static_cast<std::size_t>(cls) < kDetectionClassCount;
}

std::size_t index_of(std::int32_t cls) noexcept { return static_cast<std::size_t>(cls); }

// NaN ranks with -inf, last: a strict weak order even for inputs the evaluator would have
// rejected, so average_precision never sorts with an invalid comparator.
float rank_key(float score) noexcept {
  return std::isnan(score) ? -std::numeric_limits<float>::infinity() : score;
}

// Indices of `boxes` by descending score; equal scores keep their given order.
std::vector<std::size_t> by_descending_score(std::span<const Detection> boxes) {
  std::vector<std::size_t> order(boxes.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return rank_key(boxes[a].score) > rank_key(boxes[b].score);
  });
  return order;
}

// The not-yet-taken column in [begin, end) of one IoU row with the highest IoU, the first
// one on ties (np.argmax); none when that IoU is below the threshold ([EV]: FP when
// max(ious) < iou_thresh) or the range holds no free column.
std::optional<std::size_t> best_match(std::span<const float> row, std::size_t begin, std::size_t end,
                                      const std::vector<char>& taken, double threshold) noexcept {
  std::optional<std::size_t> best;
  for (std::size_t j = begin; j < end; ++j) {
    if (taken[j] == 0 && (!best || row[j] > row[*best])) best = j;
  }
  if (best && static_cast<double>(row[*best]) < threshold) best.reset();
  return best;
}

// Weighted mean over the present classes of value(c), the weights renormalised.
template <typename Value>
double merge_present(const std::array<ClassAp, kDetectionClassCount>& classes, Value value) noexcept {
  double sum = 0.0;
  double weights = 0.0;
  for (std::size_t c = 0; c < kDetectionClassCount; ++c) {
    if (!classes[c].present) continue;
    sum += kClassMergeWeights[c] * value(classes[c]);
    weights += kClassMergeWeights[c];
  }
  return weights > 0.0 ? sum / weights : 0.0;
}

MergedAp merge_classes(const std::array<ClassAp, kDetectionClassCount>& classes) noexcept {
  MergedAp m;
  for (std::size_t c = 0; c < kDetectionClassCount; ++c) {
    m.classes_present[c] = classes[c].present;
    m.present = m.present || classes[c].present;
  }
  for (std::size_t k = 0; k < kApIouCount; ++k) {
    m.ap[k] = merge_present(classes, [k](const ClassAp& a) { return a.ap[k]; });
  }
  m.composite = merge_present(classes, [](const ClassAp& a) { return a.composite; });
  return m;
}

std::string ap_key(double threshold) {
  return "ap" + std::to_string(static_cast<int>(std::lround(threshold * 100.0)));
}

nlohmann::json ap_json(const std::array<double, kApIouCount>& thresholds, const std::array<double, kApIouCount>& ap,
                       double composite, bool present) {
  nlohmann::json j = nlohmann::json::object();
  for (std::size_t k = 0; k < kApIouCount; ++k) {
    j[ap_key(thresholds[k])] = present ? nlohmann::json(ap[k]) : nlohmann::json(nullptr);
  }
  j["composite"] = present ? nlohmann::json(composite) : nlohmann::json(nullptr);
  return j;
}

std::string class_token(std::int32_t cls) {
  const std::string_view name = detection_class_name(cls);
  return name.empty() ? std::to_string(cls) : std::string(name);
}

void write_line(std::string& out, std::uint64_t frame, BoxRole role, const Detection& b) {
  // Wide enough for nine %.4f floats at FLT_MAX (45 characters each) and the prefix.
  std::array<char, 640> line{};
  const std::string cls = class_token(b.cls);
  const int n = std::snprintf(line.data(), line.size(), "frame %llu %s %s %.4f %.4f %.4f %.4f %.4f %.4f %.4f %.4f\n",
                              static_cast<unsigned long long>(frame), to_string(role).data(), cls.c_str(),
                              static_cast<double>(b.x), static_cast<double>(b.y), static_cast<double>(b.z),
                              static_cast<double>(b.length), static_cast<double>(b.width),
                              static_cast<double>(b.height), static_cast<double>(b.yaw), static_cast<double>(b.score));
  if (n > 0) out.append(line.data(), std::min(static_cast<std::size_t>(n), line.size() - 1));
}

std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r' || line[i] == '\n')) ++i;
    const std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t' && line[i] != '\r' && line[i] != '\n') ++i;
    if (i > start) fields.push_back(line.substr(start, i - start));
  }
  return fields;
}

template <typename T>
bool parse_whole(std::string_view text, T& value) noexcept {
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, value);
  return ec == std::errc() && ptr == end;
}

std::optional<BoxRole> parse_role(std::string_view text) noexcept {
  for (BoxRole r : {BoxRole::kDetection, BoxRole::kGroundTruth, BoxRole::kIgnored}) {
    if (text == to_string(r)) return r;
  }
  return std::nullopt;
}

std::optional<std::int32_t> parse_class(std::string_view text) noexcept {
  for (std::int32_t c = 0; c < static_cast<std::int32_t>(kDetectionClassCount); ++c) {
    if (text == detection_class_name(c)) return c;
  }
  std::int32_t c = 0;
  if (parse_whole(text, c)) return c;
  return std::nullopt;
}

platform::Unexpected<platform::InitError> line_error(std::string_view what, std::string_view line) {
  return platform::unexpected(
      platform::InitError{"detection line: " + std::string(what) + ": '" + std::string(line) + "'"});
}

}  // namespace

std::string_view detection_class_name(std::int32_t cls) noexcept {
  return known_class(cls) ? to_string(static_cast<ActorClass>(cls)) : std::string_view{};
}

std::optional<double> average_precision(std::span<const ScoredMatch> matches, std::uint64_t ground_truths) {
  if (ground_truths == 0) return std::nullopt;  // recall 0 / 0: no AP, not NaN
  std::vector<ScoredMatch> ranked(matches.begin(), matches.end());
  std::stable_sort(ranked.begin(), ranked.end(), [](const ScoredMatch& a, const ScoredMatch& b) {
    return rank_key(a.score) > rank_key(b.score);
  });

  // [EV voc_ap]: mrec = [0, rec..., 1], mpre = [0, prec..., 0].
  const std::size_t n = ranked.size();
  std::vector<double> mrec(n + 2, 0.0);
  std::vector<double> mpre(n + 2, 0.0);
  const auto gt = static_cast<double>(ground_truths);
  std::uint64_t tp = 0;
  for (std::size_t i = 0; i < n; ++i) {
    tp += ranked[i].tp ? 1U : 0U;
    mrec[i + 1] = static_cast<double>(tp) / gt;
    mpre[i + 1] = static_cast<double>(tp) / static_cast<double>(i + 1);
  }
  mrec[n + 1] = 1.0;
  // Precision envelope: the best precision at this recall or any higher one.
  for (std::size_t i = n + 1; i-- > 0;) mpre[i] = std::max(mpre[i], mpre[i + 1]);
  double ap = 0.0;
  for (std::size_t i = 1; i < n + 2; ++i) {
    if (mrec[i] != mrec[i - 1]) ap += (mrec[i] - mrec[i - 1]) * mpre[i];
  }
  return ap;
}

double composite_ap(const std::array<double, kApIouCount>& ap) noexcept {
  double sum = 0.0;
  for (std::size_t k = 0; k < kApIouCount; ++k) sum += kCompositeIouWeights[k] * ap[k];
  return sum;
}

platform::Expected<DetectionEvaluator, platform::InitError> DetectionEvaluator::create(
    const std::array<double, kApIouCount>& iou_thresholds) {
  for (double t : iou_thresholds) {
    // 0 would match disjoint boxes (IoU 0 >= 0); above 1 nothing could ever match.
    if (!std::isfinite(t) || t <= 0.0 || t > 1.0) {
      return platform::unexpected(
          platform::InitError{"DetectionEvaluator: IoU thresholds must be in (0, 1], got " + std::to_string(t)});
    }
  }
  return DetectionEvaluator(iou_thresholds);
}

void DetectionEvaluator::add_frame(std::span<const Detection> detections, std::span<const Detection> ground_truth,
                                   std::span<const Detection> ignored_ground_truth) {
  ++frames_;
  std::array<std::vector<Detection>, kDetectionClassCount> dets;
  std::array<std::vector<Detection>, kDetectionClassCount> gts;
  std::array<std::vector<Detection>, kDetectionClassCount> ignored;
  for (const Detection& d : detections) {
    if (known_class(d.cls) && std::isfinite(d.score)) {
      dets[index_of(d.cls)].push_back(d);
    } else {
      ++rejected_detections_;
    }
  }
  const auto split = [this](std::span<const Detection> boxes, auto& by_class) {
    for (const Detection& b : boxes) {
      if (known_class(b.cls)) {
        by_class[index_of(b.cls)].push_back(b);
      } else {
        ++rejected_ground_truths_;
      }
    }
  };
  split(ground_truth, gts);
  split(ignored_ground_truth, ignored);
  for (std::size_t c = 0; c < kDetectionClassCount; ++c) {
    add_class(static_cast<std::int32_t>(c), dets[c], gts[c], ignored[c]);
  }
}

void DetectionEvaluator::add_class(std::int32_t cls, std::span<const Detection> detections,
                                   std::span<const Detection> ground_truth,
                                   std::span<const Detection> ignored_ground_truth) {
  ClassCounts& counts = counts_[index_of(cls)];
  counts.ground_truths += ground_truth.size();
  counts.ignored_ground_truths += ignored_ground_truth.size();
  counts.detections += detections.size();

  // IoU of every ranked detection with every box, cared-for columns first, computed once
  // for all thresholds.
  const std::vector<std::size_t> order = by_descending_score(detections);
  const std::size_t cared = ground_truth.size();
  const std::size_t cols = cared + ignored_ground_truth.size();
  std::vector<float> iou(order.size() * cols);
  for (std::size_t r = 0; r < order.size(); ++r) {
    for (std::size_t j = 0; j < cols; ++j) {
      const Detection& box = j < cared ? ground_truth[j] : ignored_ground_truth[j - cared];
      iou[r * cols + j] = kernels::bev_iou(detections[order[r]], box);
    }
  }

  std::vector<char> taken(cols);
  for (std::size_t k = 0; k < kApIouCount; ++k) {
    std::fill(taken.begin(), taken.end(), char{0});
    std::vector<ScoredMatch>& records = matches_[index_of(cls)][k];
    for (std::size_t r = 0; r < order.size(); ++r) {
      const std::span<const float> row(iou.data() + r * cols, cols);
      const float score = detections[order[r]].score;
      if (const auto j = best_match(row, 0, cared, taken, thresholds_[k])) {
        taken[*j] = 1;
        ++counts.tp[k];
        records.push_back({score, true});
      } else if (const auto i = best_match(row, cared, cols, taken, thresholds_[k])) {
        taken[*i] = 1;  // dropped: neither TP nor FP, not ranked
        ++counts.dropped[k];
      } else {
        ++counts.fp[k];
        records.push_back({score, false});
      }
    }
  }
}

DetectionEvalResult DetectionEvaluator::result() const {
  DetectionEvalResult out;
  out.iou_thresholds = thresholds_;
  out.frames = frames_;
  out.counts = counts_;
  out.rejected_detections = rejected_detections_;
  out.rejected_ground_truths = rejected_ground_truths_;
  for (std::size_t c = 0; c < kDetectionClassCount; ++c) {
    ClassAp& a = out.classes[c];
    a.present = counts_[c].ground_truths > 0;
    if (!a.present) continue;
    for (std::size_t k = 0; k < kApIouCount; ++k) {
      a.ap[k] = average_precision(matches_[c][k], counts_[c].ground_truths).value_or(0.0);
    }
    a.composite = composite_ap(a.ap);
  }
  out.merged = merge_classes(out.classes);
  return out;
}

std::string detection_json(const DetectionEvalResult& r) {
  nlohmann::json j;
  j["iou_thresholds"] = r.iou_thresholds;
  j["frames"] = r.frames;
  nlohmann::json classes = nlohmann::json::object();
  for (std::size_t c = 0; c < kDetectionClassCount; ++c) {
    const ClassAp& a = r.classes[c];
    const ClassCounts& n = r.counts[c];
    nlohmann::json cj = ap_json(r.iou_thresholds, a.ap, a.composite, a.present);
    cj["present"] = a.present;
    cj["ground_truths"] = n.ground_truths;
    cj["ignored_ground_truths"] = n.ignored_ground_truths;
    cj["detections"] = n.detections;
    cj["tp"] = n.tp;
    cj["fp"] = n.fp;
    cj["dropped"] = n.dropped;
    classes[std::string(detection_class_name(static_cast<std::int32_t>(c)))] = std::move(cj);
  }
  j["classes"] = std::move(classes);
  nlohmann::json merged = ap_json(r.iou_thresholds, r.merged.ap, r.merged.composite, r.merged.present);
  merged["present"] = r.merged.present;
  merged["classes_present"] = nlohmann::json::array();
  for (std::size_t c = 0; c < kDetectionClassCount; ++c) {
    if (r.merged.classes_present[c]) {
      merged["classes_present"].push_back(std::string(detection_class_name(static_cast<std::int32_t>(c))));
    }
  }
  j["merged"] = std::move(merged);
  j["rejected_detections"] = r.rejected_detections;
  j["rejected_ground_truths"] = r.rejected_ground_truths;
  return j.dump(2);
}

std::string_view to_string(BoxRole role) noexcept {
  switch (role) {
    case BoxRole::kDetection: return "det";
    case BoxRole::kGroundTruth: return "gt";
    case BoxRole::kIgnored: return "ignored";
  }
  return "det";
}

void write_detection_lines(std::string& out, std::uint64_t frame, std::span<const Detection> detections,
                           std::span<const Detection> ground_truth, std::span<const Detection> ignored_ground_truth) {
  for (const Detection& b : detections) write_line(out, frame, BoxRole::kDetection, b);
  for (const Detection& b : ground_truth) write_line(out, frame, BoxRole::kGroundTruth, b);
  for (const Detection& b : ignored_ground_truth) write_line(out, frame, BoxRole::kIgnored, b);
}

platform::Expected<DetectionLine, platform::InitError> parse_detection_line(std::string_view line) {
  const std::vector<std::string_view> f = split_fields(line);
  if (f.size() != 12) return line_error("expected 12 fields", line);
  if (f[0] != "frame") return line_error("expected 'frame' first", line);
  DetectionLine out;
  if (!parse_whole(f[1], out.frame)) return line_error("bad frame index", line);
  const std::optional<BoxRole> role = parse_role(f[2]);
  if (!role) return line_error("role must be det, gt or ignored", line);
  out.role = *role;
  const std::optional<std::int32_t> cls = parse_class(f[3]);
  if (!cls) return line_error("bad class", line);
  out.box.cls = *cls;
  float* const values[] = {&out.box.x,      &out.box.y,      &out.box.z,   &out.box.length,
                           &out.box.width,  &out.box.height, &out.box.yaw, &out.box.score};
  for (std::size_t i = 0; i < 8; ++i) {
    if (!parse_whole(f[4 + i], *values[i])) return line_error("bad number", line);
  }
  return out;
}

}  // namespace s2d::sim
