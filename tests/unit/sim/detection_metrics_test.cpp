#include "s2d/sim_harness/detection_metrics.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <initializer_list>
#include <limits>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

namespace s2d::sim {
namespace {

using kernels::Detection;

constexpr std::int32_t kVehicle = 0;
constexpr std::int32_t kBicycle = 1;
constexpr std::int32_t kPedestrian = 2;
constexpr std::size_t k30 = 0;
constexpr std::size_t k50 = 1;
constexpr std::size_t k70 = 2;

// Boxes 4 m x 2 m by default. Two such axis-aligned boxes offset by d along x (d < 4)
// overlap in (4 - d) x 2, so IoU = 2 (4 - d) / (16 - 2 (4 - d)) = (4 - d) / (4 + d):
// d = 1 gives 0.6, d = 0.5 gives 7/9, d = 1.5 gives 5/11, d = 2 gives 1/3.
Detection box(std::int32_t cls, float x, float y = 0.0F, float score = 0.0F, float length = 4.0F,
              float width = 2.0F, float yaw = 0.0F) {
  Detection d;
  d.x = x;
  d.y = y;
  d.z = 0.8F;
  d.length = length;
  d.width = width;
  d.height = 1.6F;
  d.yaw = yaw;
  d.score = score;
  d.cls = cls;
  return d;
}

Detection scored(Detection d, float score) {
  d.score = score;
  return d;
}

DetectionEvalResult evaluate_one(const std::vector<Detection>& dets, const std::vector<Detection>& gt,
                                 const std::vector<Detection>& ignored = {}) {
  DetectionEvaluator e;
  e.add_frame(dets, gt, ignored);
  return e.result();
}

TEST(DetectionMetrics, PerfectDetectionsGiveApOneAtEveryIou) {
  DetectionEvaluator e;
  for (int f = 0; f < 3; ++f) {
    const float x0 = static_cast<float>(10 * f);
    std::vector<Detection> gt{box(kVehicle, x0), box(kVehicle, x0, 10.0F), box(kBicycle, x0, 20.0F, 0.0F, 1.8F, 0.6F),
                              box(kPedestrian, x0, 30.0F, 0.0F, 0.6F, 0.6F, 0.3F)};
    std::vector<Detection> dets;
    for (std::size_t i = 0; i < gt.size(); ++i) dets.push_back(scored(gt[i], 0.9F - 0.1F * static_cast<float>(i)));
    e.add_frame(dets, gt);
  }
  const DetectionEvalResult r = e.result();
  EXPECT_EQ(r.frames, 3U);
  for (std::size_t c = 0; c < kDetectionClassCount; ++c) {
    EXPECT_TRUE(r.classes[c].present);
    for (std::size_t k = 0; k < kApIouCount; ++k) {
      EXPECT_DOUBLE_EQ(r.classes[c].ap[k], 1.0) << c << " " << k;
      EXPECT_EQ(r.counts[c].tp[k], r.counts[c].ground_truths);
      EXPECT_EQ(r.counts[c].fp[k], 0U);
    }
    EXPECT_DOUBLE_EQ(r.classes[c].composite, 1.0);
  }
  EXPECT_EQ(r.counts[kVehicle].ground_truths, 6U);
  EXPECT_EQ(r.counts[kBicycle].detections, 3U);
  EXPECT_TRUE(r.merged.present);
  for (double ap : r.merged.ap) EXPECT_DOUBLE_EQ(ap, 1.0);
  EXPECT_DOUBLE_EQ(r.merged.composite, 1.0);
}

TEST(DetectionMetrics, AllPointInterpolationOfAKnownSequence) {
  // 4 ground truths 20 m apart, the last never detected; detections, given shuffled:
  // 0.9 TP, 0.8 FP, 0.7 TP, 0.6 FP, 0.5 TP.
  //   recall    1/4  1/4  2/4  2/4  3/4
  //   precision 1    1/2  2/3  1/2  3/5
  // mrec = [0, 1/4, 1/4, 1/2, 1/2, 3/4, 1], mpre = [0, 1, 1/2, 2/3, 1/2, 3/5, 0], whose
  // envelope from the right is [1, 1, 2/3, 2/3, 3/5, 3/5, 0]. Recall steps at i = 1, 3, 5, 6:
  // AP = 1/4 * 1 + 1/4 * 2/3 + 1/4 * 3/5 + 1/4 * 0 = 1/4 + 1/6 + 3/20 = 17/30.
  const std::vector<Detection> gt{box(kVehicle, 0.0F), box(kVehicle, 20.0F), box(kVehicle, 40.0F),
                                  box(kVehicle, 60.0F)};
  const std::vector<Detection> dets{box(kVehicle, 20.0F, 0.0F, 0.7F), box(kVehicle, 100.0F, 0.0F, 0.6F),
                                    box(kVehicle, 0.0F, 0.0F, 0.9F), box(kVehicle, 40.0F, 0.0F, 0.5F),
                                    box(kVehicle, 120.0F, 0.0F, 0.8F)};
  const DetectionEvalResult r = evaluate_one(dets, gt);
  for (std::size_t k = 0; k < kApIouCount; ++k) {
    EXPECT_NEAR(r.classes[kVehicle].ap[k], 17.0 / 30.0, 1e-12);
    EXPECT_EQ(r.counts[kVehicle].tp[k], 3U);
    EXPECT_EQ(r.counts[kVehicle].fp[k], 2U);
  }
  EXPECT_EQ(r.counts[kVehicle].ground_truths, 4U);
  EXPECT_EQ(r.counts[kVehicle].detections, 5U);
}

TEST(DetectionMetrics, AveragePrecisionUsesThePrecisionEnvelope) {
  // 3 ground truths; ranked TP, FP, FP, TP, TP (given out of order).
  //   recall 1/3 1/3 1/3 2/3 1; precision 1 1/2 1/3 1/2 3/5.
  // Envelope: [1, 1, 3/5, 3/5, 3/5, 3/5, 0]: the dip after the first hit is lifted to the
  // 3/5 reached later. AP = 1/3 * 1 + 1/3 * 3/5 + 1/3 * 3/5 = 11/15.
  const std::vector<ScoredMatch> m{{0.5F, true}, {0.8F, false}, {0.9F, true}, {0.7F, false}, {0.6F, true}};
  const std::optional<double> ap = average_precision(m, 3);
  ASSERT_TRUE(ap.has_value());
  EXPECT_NEAR(*ap, 11.0 / 15.0, 1e-12);
  // No ground truth: no AP. Ground truth, no detections: 0.
  EXPECT_FALSE(average_precision(m, 0).has_value());
  EXPECT_EQ(average_precision({}, 5).value(), 0.0);
  // Every detection false: 0.
  const std::vector<ScoredMatch> misses{{0.9F, false}, {0.4F, false}};
  EXPECT_EQ(average_precision(misses, 2).value(), 0.0);
}

TEST(DetectionMetrics, EqualScoresKeepTheirGivenOrder) {
  // Stable ranking: with equal scores, FP given first ranks first. 1 ground truth:
  // FP then TP: recall 0, 1; precision 0, 1/2 -> AP = 1 * 1/2. TP then FP: AP = 1.
  const std::vector<ScoredMatch> fp_first{{0.5F, false}, {0.5F, true}};
  const std::vector<ScoredMatch> tp_first{{0.5F, true}, {0.5F, false}};
  EXPECT_DOUBLE_EQ(average_precision(fp_first, 1).value(), 0.5);
  EXPECT_DOUBLE_EQ(average_precision(tp_first, 1).value(), 1.0);
}

TEST(DetectionMetrics, IouSixTenthsIsTruePositiveAtLowThresholdsOnly) {
  // Offset 1 m along x: IoU = (4 - 1) / (4 + 1) = 0.6.
  const Detection gt = box(kVehicle, 0.0F);
  const Detection det = box(kVehicle, 1.0F, 0.0F, 0.9F);
  ASSERT_NEAR(kernels::bev_iou(det, gt), 0.6F, 1e-6F);
  const DetectionEvalResult r = evaluate_one({det}, {gt});
  EXPECT_DOUBLE_EQ(r.classes[kVehicle].ap[k30], 1.0);
  EXPECT_DOUBLE_EQ(r.classes[kVehicle].ap[k50], 1.0);
  EXPECT_DOUBLE_EQ(r.classes[kVehicle].ap[k70], 0.0);
  const ClassCounts& n = r.counts[kVehicle];
  EXPECT_EQ(n.tp, (std::array<std::uint64_t, 3>{1, 1, 0}));
  EXPECT_EQ(n.fp, (std::array<std::uint64_t, 3>{0, 0, 1}));
  // Composite: 0.3 * 1 + 0.3 * 1 + 0.4 * 0.
  EXPECT_DOUBLE_EQ(r.classes[kVehicle].composite, 0.6);
}

TEST(DetectionMetrics, RotatedBoxAtRightAnglesHasIouOneThird) {
  // A 4 x 2 box turned by 90 degrees on the same centre: overlap 2 x 2 = 4, union
  // 8 + 8 - 4 = 12, IoU 1/3: TP at 0.3 only.
  const Detection gt = box(kVehicle, 0.0F);
  const Detection det = box(kVehicle, 0.0F, 0.0F, 0.9F, 4.0F, 2.0F, std::numbers::pi_v<float> / 2.0F);
  ASSERT_NEAR(kernels::bev_iou(det, gt), 1.0F / 3.0F, 1e-6F);
  const DetectionEvalResult r = evaluate_one({det}, {gt});
  EXPECT_EQ(r.counts[kVehicle].tp, (std::array<std::uint64_t, 3>{1, 0, 0}));
  EXPECT_DOUBLE_EQ(r.classes[kVehicle].ap[k30], 1.0);
  EXPECT_DOUBLE_EQ(r.classes[kVehicle].ap[k50], 0.0);
}

TEST(DetectionMetrics, IouEqualToTheThresholdMatches) {
  // [EV] counts FP only when max IoU < threshold. A 2 x 2 box centred in a 4 x 2 box: IoU
  // 4 / 8 = 0.5 exactly, so it is a TP at 0.5.
  const Detection gt = box(kVehicle, 0.0F);
  const Detection det = box(kVehicle, 0.0F, 0.0F, 0.9F, 2.0F, 2.0F);
  ASSERT_EQ(kernels::bev_iou(det, gt), 0.5F);
  const DetectionEvalResult r = evaluate_one({det}, {gt});
  EXPECT_EQ(r.counts[kVehicle].tp, (std::array<std::uint64_t, 3>{1, 1, 0}));
}

TEST(DetectionMetrics, DuplicateDetectionIsOneTrueAndOneFalsePositive) {
  // The better-scored copy takes the box; the second finds it matched. Ranked TP, FP with
  // 1 ground truth: recall reaches 1 at precision 1, so AP stays 1.
  const Detection gt = box(kVehicle, 0.0F);
  const DetectionEvalResult r = evaluate_one({scored(gt, 0.8F), scored(gt, 0.9F)}, {gt});
  for (std::size_t k = 0; k < kApIouCount; ++k) {
    EXPECT_EQ(r.counts[kVehicle].tp[k], 1U);
    EXPECT_EQ(r.counts[kVehicle].fp[k], 1U);
    EXPECT_DOUBLE_EQ(r.classes[kVehicle].ap[k], 1.0);
  }
}

TEST(DetectionMetrics, HigherScoreMatchesFirstAndTakesItsBox) {
  // A loose copy (IoU 0.6) scored above an exact one: the loose copy takes the box at 0.3
  // and 0.5 and the exact one becomes the FP; at 0.7 the loose copy misses and the exact
  // one matches. Ranked at 0.3 and 0.5: TP (0.9), FP (0.8): AP 1; at 0.7: FP, TP: AP 1/2.
  const Detection gt = box(kVehicle, 0.0F);
  const DetectionEvalResult r = evaluate_one({box(kVehicle, 0.0F, 0.0F, 0.8F), box(kVehicle, 1.0F, 0.0F, 0.9F)}, {gt});
  EXPECT_EQ(r.counts[kVehicle].tp, (std::array<std::uint64_t, 3>{1, 1, 1}));
  EXPECT_EQ(r.counts[kVehicle].fp, (std::array<std::uint64_t, 3>{1, 1, 1}));
  EXPECT_DOUBLE_EQ(r.classes[kVehicle].ap[k50], 1.0);
  EXPECT_DOUBLE_EQ(r.classes[kVehicle].ap[k70], 0.5);
}

TEST(DetectionMetrics, EachDetectionTakesTheFreeBoxOfHighestIou) {
  // Ground truth at x = 0 and x = 1.5. The first detection (x = 1) overlaps both: IoU 0.6
  // with the first, (4 - 0.5) / (4 + 0.5) = 7/9 with the second, so it takes the second.
  // The next (x = 0) then finds the first free: IoU 1. Had the first detection taken the
  // first box, the second would have had only IoU 5/11 < 0.5 left.
  const std::vector<Detection> gt{box(kVehicle, 0.0F), box(kVehicle, 1.5F)};
  const DetectionEvalResult r = evaluate_one({box(kVehicle, 1.0F, 0.0F, 0.9F), box(kVehicle, 0.0F, 0.0F, 0.8F)}, gt);
  EXPECT_EQ(r.counts[kVehicle].tp, (std::array<std::uint64_t, 3>{2, 2, 2}));
  EXPECT_DOUBLE_EQ(r.classes[kVehicle].ap[k50], 1.0);
}

TEST(DetectionMetrics, EqualIouGoesToTheBoxGivenFirst) {
  // A detection halfway between boxes at x = -1 and x = 1 (IoU 0.6 with each) takes the
  // first given. A second detection exactly on the first box then has only the other box
  // left, IoU (4 - 2) / (4 + 2) = 1/3: a TP at 0.3, an FP at 0.5. At 0.7 the middle one
  // matches nothing (FP) and the second takes its own box (TP).
  const std::vector<Detection> gt{box(kVehicle, -1.0F), box(kVehicle, 1.0F)};
  const Detection middle = box(kVehicle, 0.0F, 0.0F, 0.9F);
  ASSERT_EQ(kernels::bev_iou(middle, gt[0]), kernels::bev_iou(middle, gt[1]));
  const DetectionEvalResult r = evaluate_one({middle, box(kVehicle, -1.0F, 0.0F, 0.8F)}, gt);
  EXPECT_EQ(r.counts[kVehicle].tp, (std::array<std::uint64_t, 3>{2, 1, 1}));
  EXPECT_EQ(r.counts[kVehicle].fp, (std::array<std::uint64_t, 3>{0, 1, 1}));
}

TEST(DetectionMetrics, ClassesAreMatchedSeparately) {
  // A vehicle detection exactly on a pedestrian: an FP of the vehicle class, and the
  // pedestrian is missed (AP 0). Vehicle has no ground truth: absent.
  const Detection ped = box(kPedestrian, 5.0F, 5.0F, 0.0F, 0.6F, 0.6F);
  Detection as_vehicle = scored(ped, 0.9F);
  as_vehicle.cls = kVehicle;
  const DetectionEvalResult r = evaluate_one({as_vehicle}, {ped});
  EXPECT_EQ(r.counts[kVehicle].fp, (std::array<std::uint64_t, 3>{1, 1, 1}));
  EXPECT_FALSE(r.classes[kVehicle].present);
  EXPECT_TRUE(r.classes[kPedestrian].present);
  EXPECT_EQ(r.counts[kPedestrian].tp, (std::array<std::uint64_t, 3>{0, 0, 0}));
  for (double ap : r.classes[kPedestrian].ap) EXPECT_EQ(ap, 0.0);
}

TEST(DetectionMetrics, NoGroundTruthIsAbsentAndNoDetectionsIsZero) {
  // Vehicles: detections but never ground truth -> absent. Bicycles: ground truth, no
  // detections -> AP 0, present. Pedestrians: nothing at all -> absent.
  const DetectionEvalResult r = evaluate_one({box(kVehicle, 0.0F, 0.0F, 0.9F)}, {box(kBicycle, 30.0F)});
  EXPECT_FALSE(r.classes[kVehicle].present);
  EXPECT_FALSE(r.classes[kPedestrian].present);
  ASSERT_TRUE(r.classes[kBicycle].present);
  for (double ap : r.classes[kBicycle].ap) EXPECT_EQ(ap, 0.0);
  EXPECT_EQ(r.classes[kBicycle].composite, 0.0);
  for (const ClassAp& a : r.classes) {
    for (double ap : a.ap) EXPECT_FALSE(std::isnan(ap));
  }
  EXPECT_EQ(r.merged.classes_present, (std::array<bool, 3>{false, true, false}));
  EXPECT_EQ(r.merged.composite, 0.0);

  // JSON: absent is null, not NaN or 0.
  const nlohmann::json j = nlohmann::json::parse(detection_json(r));
  EXPECT_TRUE(j["classes"]["vehicle"]["ap50"].is_null());
  EXPECT_TRUE(j["classes"]["vehicle"]["composite"].is_null());
  EXPECT_EQ(j["classes"]["vehicle"]["present"], false);
  EXPECT_EQ(j["classes"]["vehicle"]["fp"], nlohmann::json::array({1, 1, 1}));
  EXPECT_EQ(j["classes"]["bicycle"]["ap70"], 0.0);
  EXPECT_EQ(j["classes"]["bicycle"]["ground_truths"], 1);
  EXPECT_EQ(j["merged"]["classes_present"], nlohmann::json::array({"bicycle"}));
}

TEST(DetectionMetrics, NothingAtAllLeavesTheMergeAbsent) {
  DetectionEvaluator e;
  e.add_frame({}, {});
  const DetectionEvalResult r = e.result();
  EXPECT_EQ(r.frames, 1U);
  EXPECT_FALSE(r.merged.present);
  const nlohmann::json j = nlohmann::json::parse(detection_json(r));
  EXPECT_TRUE(j["merged"]["composite"].is_null());
  EXPECT_TRUE(j["merged"]["ap30"].is_null());
}

TEST(DetectionMetrics, IgnoredGroundTruthDropsOneDetectionAndIsNotCounted) {
  // Cared-for box at x = 0, ignored box at x = 20. Detections: 0.95 on the ignored box
  // (dropped), 0.9 on the cared-for box (TP), 0.85 on the ignored box again (FP: it absorbs
  // only one), 0.5 on nothing (FP). Ranked: TP, FP, FP with 1 ground truth: AP 1. Had the
  // first been an FP, AP would be 1/2.
  const std::vector<Detection> dets{box(kVehicle, 20.0F, 0.0F, 0.95F), box(kVehicle, 0.0F, 0.0F, 0.9F),
                                    box(kVehicle, 20.0F, 0.0F, 0.85F), box(kVehicle, 50.0F, 0.0F, 0.5F)};
  const DetectionEvalResult r = evaluate_one(dets, {box(kVehicle, 0.0F)}, {box(kVehicle, 20.0F)});
  const ClassCounts& n = r.counts[kVehicle];
  EXPECT_EQ(n.ground_truths, 1U);
  EXPECT_EQ(n.ignored_ground_truths, 1U);
  EXPECT_EQ(n.detections, 4U);
  EXPECT_EQ(n.tp, (std::array<std::uint64_t, 3>{1, 1, 1}));
  EXPECT_EQ(n.fp, (std::array<std::uint64_t, 3>{2, 2, 2}));
  EXPECT_EQ(n.dropped, (std::array<std::uint64_t, 3>{1, 1, 1}));
  for (double ap : r.classes[kVehicle].ap) EXPECT_DOUBLE_EQ(ap, 1.0);
}

TEST(DetectionMetrics, CaredForGroundTruthIsTriedBeforeIgnored) {
  // The detection sits exactly on an ignored box and 1 m off a cared-for one (IoU 0.6). At
  // 0.3 and 0.5 it matches the cared-for box although the ignored one fits better; at 0.7
  // the cared-for box is out of reach and the detection is dropped on the ignored one.
  const Detection det = box(kVehicle, 1.0F, 0.0F, 0.9F);
  const DetectionEvalResult r = evaluate_one({det}, {box(kVehicle, 0.0F)}, {box(kVehicle, 1.0F)});
  const ClassCounts& n = r.counts[kVehicle];
  EXPECT_EQ(n.tp, (std::array<std::uint64_t, 3>{1, 1, 0}));
  EXPECT_EQ(n.dropped, (std::array<std::uint64_t, 3>{0, 0, 1}));
  EXPECT_EQ(n.fp, (std::array<std::uint64_t, 3>{0, 0, 0}));
  // At 0.7: nothing ranked, 1 ground truth: AP 0.
  EXPECT_DOUBLE_EQ(r.classes[kVehicle].ap[k70], 0.0);
}

TEST(DetectionMetrics, OnlyIgnoredGroundTruthLeavesTheClassAbsent) {
  const DetectionEvalResult r = evaluate_one({box(kVehicle, 0.0F, 0.0F, 0.9F)}, {}, {box(kVehicle, 0.0F)});
  EXPECT_FALSE(r.classes[kVehicle].present);
  EXPECT_EQ(r.counts[kVehicle].dropped, (std::array<std::uint64_t, 3>{1, 1, 1}));
}

TEST(DetectionMetrics, DetectionsAreRankedGloballyAcrossFrames) {
  // Frame 1: its box is missed and an FP scores 0.4. Frame 2: a TP scores 0.9. Ranked
  // globally: TP, FP over 2 ground truths: recall 1/2 at precision 1, AP 1/2. In frame
  // order (FP, TP) it would be 1/2 * 1/2 = 1/4.
  const auto run = [](bool reversed) {
    DetectionEvaluator e;
    const std::vector<Detection> gt1{box(kVehicle, 0.0F)};
    const std::vector<Detection> det1{box(kVehicle, 30.0F, 0.0F, 0.4F)};
    const std::vector<Detection> gt2{box(kVehicle, 5.0F)};
    const std::vector<Detection> det2{box(kVehicle, 5.0F, 0.0F, 0.9F)};
    if (reversed) {
      e.add_frame(det2, gt2);
      e.add_frame(det1, gt1);
    } else {
      e.add_frame(det1, gt1);
      e.add_frame(det2, gt2);
    }
    return e.result();
  };
  for (bool reversed : {false, true}) {
    const DetectionEvalResult r = run(reversed);
    EXPECT_EQ(r.counts[kVehicle].ground_truths, 2U);
    for (double ap : r.classes[kVehicle].ap) EXPECT_DOUBLE_EQ(ap, 0.5);
  }
}

TEST(DetectionMetrics, MatchingStaysWithinAFrame) {
  // A detection in frame 2 lies where frame 1's box was: frame 1's box is not a candidate.
  DetectionEvaluator e;
  e.add_frame({}, std::vector<Detection>{box(kVehicle, 0.0F)});
  e.add_frame(std::vector<Detection>{box(kVehicle, 0.0F, 0.0F, 0.9F)}, {});
  const DetectionEvalResult r = e.result();
  EXPECT_EQ(r.counts[kVehicle].fp, (std::array<std::uint64_t, 3>{1, 1, 1}));
  EXPECT_EQ(r.classes[kVehicle].ap[k30], 0.0);
}

TEST(DetectionMetrics, CompositeAndClassMergeWeights) {
  EXPECT_DOUBLE_EQ(composite_ap({1.0, 0.5, 0.25}), 0.3 + 0.15 + 0.1);
  // Vehicle: IoU 0.6 -> AP (1, 1, 0), composite 0.6. Bicycle: exact -> 1, composite 1.
  // Pedestrian: missed -> 0.
  const std::vector<Detection> gt{box(kVehicle, 0.0F), box(kBicycle, 20.0F, 0.0F, 0.0F, 1.8F, 0.6F),
                                  box(kPedestrian, 40.0F, 0.0F, 0.0F, 0.6F, 0.6F)};
  const std::vector<Detection> dets{box(kVehicle, 1.0F, 0.0F, 0.9F), scored(gt[1], 0.8F)};
  const DetectionEvalResult r = evaluate_one(dets, gt);
  EXPECT_DOUBLE_EQ(r.classes[kVehicle].composite, 0.6);
  EXPECT_DOUBLE_EQ(r.classes[kBicycle].composite, 1.0);
  EXPECT_DOUBLE_EQ(r.classes[kPedestrian].composite, 0.0);
  // Merged: 0.4 vehicle + 0.4 bicycle + 0.2 pedestrian.
  //   @0.3, @0.5: 0.4 + 0.4 + 0 = 0.8; @0.7: 0 + 0.4 + 0 = 0.4;
  //   composite: 0.4 * 0.6 + 0.4 * 1 + 0 = 0.64 (= 0.3 * 0.8 + 0.3 * 0.8 + 0.4 * 0.4).
  EXPECT_TRUE(r.merged.present);
  EXPECT_EQ(r.merged.classes_present, (std::array<bool, 3>{true, true, true}));
  EXPECT_DOUBLE_EQ(r.merged.ap[k30], 0.8);
  EXPECT_DOUBLE_EQ(r.merged.ap[k50], 0.8);
  EXPECT_DOUBLE_EQ(r.merged.ap[k70], 0.4);
  EXPECT_DOUBLE_EQ(r.merged.composite, 0.64);
  EXPECT_DOUBLE_EQ(r.merged.composite, composite_ap(r.merged.ap));

  // Without pedestrian ground truth the weights renormalise over vehicle and bicycle
  // (0.4 / 0.8 each): @0.3 1, @0.7 0.5, composite (0.6 + 1) / 2 = 0.8.
  const DetectionEvalResult two = evaluate_one(dets, {gt[0], gt[1]});
  EXPECT_EQ(two.merged.classes_present, (std::array<bool, 3>{true, true, false}));
  EXPECT_DOUBLE_EQ(two.merged.ap[k30], 1.0);
  EXPECT_DOUBLE_EQ(two.merged.ap[k70], 0.5);
  EXPECT_DOUBLE_EQ(two.merged.composite, 0.8);

  const nlohmann::json j = nlohmann::json::parse(detection_json(r));
  EXPECT_DOUBLE_EQ(j["merged"]["composite"].get<double>(), 0.64);
  EXPECT_DOUBLE_EQ(j["classes"]["vehicle"]["ap70"].get<double>(), 0.0);
  EXPECT_EQ(j["iou_thresholds"], nlohmann::json::array({0.3, 0.5, 0.7}));
}

TEST(DetectionMetrics, InvalidInputsAreRejectedAndCounted) {
  const std::vector<Detection> dets{box(5, 0.0F, 0.0F, 0.9F), box(kVehicle, 0.0F, 0.0F, std::nanf("")),
                                    box(-1, 0.0F, 0.0F, 0.9F),
                                    box(kVehicle, 0.0F, 0.0F, std::numeric_limits<float>::infinity())};
  const DetectionEvalResult r = evaluate_one(dets, {box(kVehicle, 0.0F), box(3, 0.0F)}, {box(-2, 9.0F)});
  EXPECT_EQ(r.rejected_detections, 4U);
  EXPECT_EQ(r.rejected_ground_truths, 2U);
  EXPECT_EQ(r.counts[kVehicle].detections, 0U);
  EXPECT_EQ(r.counts[kVehicle].ground_truths, 1U);
  EXPECT_EQ(r.classes[kVehicle].ap[k30], 0.0);
}

TEST(DetectionMetrics, DegenerateDetectionIsAFalsePositive) {
  const DetectionEvalResult r = evaluate_one({box(kVehicle, 0.0F, 0.0F, 0.9F, 0.0F, 2.0F)}, {box(kVehicle, 0.0F)});
  EXPECT_EQ(r.counts[kVehicle].fp, (std::array<std::uint64_t, 3>{1, 1, 1}));
}

TEST(DetectionMetrics, CustomThresholdsAreValidated) {
  EXPECT_FALSE(DetectionEvaluator::create({0.0, 0.5, 0.7}).has_value());
  EXPECT_FALSE(DetectionEvaluator::create({0.3, 1.5, 0.7}).has_value());
  EXPECT_FALSE(DetectionEvaluator::create({0.3, 0.5, std::nan("")}).has_value());
  auto e = DetectionEvaluator::create({0.1, 0.25, 0.9});
  ASSERT_TRUE(e.has_value());
  // IoU 0.6: TP at 0.1 and 0.25, FP at 0.9.
  e->add_frame(std::vector<Detection>{box(kVehicle, 1.0F, 0.0F, 0.9F)}, std::vector<Detection>{box(kVehicle, 0.0F)});
  const DetectionEvalResult r = e->result();
  EXPECT_EQ(r.iou_thresholds, (std::array<double, 3>{0.1, 0.25, 0.9}));
  EXPECT_EQ(r.counts[kVehicle].tp, (std::array<std::uint64_t, 3>{1, 1, 0}));
  const nlohmann::json j = nlohmann::json::parse(detection_json(r));
  EXPECT_EQ(j["classes"]["vehicle"]["ap25"], 1.0);
  EXPECT_EQ(j["classes"]["vehicle"]["ap90"], 0.0);
}

TEST(DetectionMetrics, ManyFramesStayConsistent) {
  // 1000 frames of 100 detections (10^5 in all): per frame 30 exact hits of 40 boxes and 70
  // far false positives scored below every hit, so each frame alone has AP 3/4 and, ranked
  // globally, every hit (scores in [0.5, 1)) comes before every miss (scores < 0.5):
  // recall 3/4 at precision 1, AP 3/4 at every IoU.
  DetectionEvaluator e;
  std::vector<Detection> gt;
  std::vector<Detection> dets;
  for (int f = 0; f < 1000; ++f) {
    gt.clear();
    dets.clear();
    for (int i = 0; i < 40; ++i) gt.push_back(box(kVehicle, static_cast<float>(10 * i), static_cast<float>(f % 7)));
    for (int i = 0; i < 30; ++i) {
      dets.push_back(scored(gt[static_cast<std::size_t>(i)], 0.5F + 0.01F * static_cast<float>(i)));
    }
    for (int i = 0; i < 70; ++i) {
      dets.push_back(box(kVehicle, static_cast<float>(10 * i), 100.0F, 0.005F * static_cast<float>(i)));
    }
    e.add_frame(dets, gt);
  }
  const DetectionEvalResult r = e.result();
  EXPECT_EQ(r.counts[kVehicle].detections, 100000U);
  EXPECT_EQ(r.counts[kVehicle].tp[k70], 30000U);
  for (double ap : r.classes[kVehicle].ap) EXPECT_NEAR(ap, 0.75, 1e-12);
}

TEST(DetectionMetrics, DumpLinesRoundTrip) {
  EXPECT_EQ(kDetectionLinesHeader.front(), '#');
  EXPECT_EQ(kDetectionLinesHeader.back(), '\n');
  Detection det = box(kVehicle, 1.25F, -3.5F, 0.9F, 4.5F, 1.8F, 0.785398F);
  det.z = 0.0625F;
  const Detection gt = box(kPedestrian, -0.5F, 2.0F, 0.0F, 0.6F, 0.6F, -1.5F);
  const Detection ignored = box(7, 12.0F, 0.0F, 0.0F);  // unknown class: written as its number
  std::string out;
  write_detection_lines(out, 42, std::span(&det, 1), std::span(&gt, 1), std::span(&ignored, 1));
  EXPECT_EQ(out,
            "frame 42 det vehicle 1.2500 -3.5000 0.0625 4.5000 1.8000 1.6000 0.7854 0.9000\n"
            "frame 42 gt pedestrian -0.5000 2.0000 0.8000 0.6000 0.6000 1.6000 -1.5000 0.0000\n"
            "frame 42 ignored 7 12.0000 0.0000 0.8000 4.0000 2.0000 1.6000 0.0000 0.0000\n");

  const std::vector<Detection> boxes{det, gt, ignored};
  const BoxRole roles[] = {BoxRole::kDetection, BoxRole::kGroundTruth, BoxRole::kIgnored};
  std::size_t start = 0;
  for (std::size_t i = 0; i < 3; ++i) {
    const std::size_t end = out.find('\n', start);
    const auto parsed = parse_detection_line(std::string_view(out).substr(start, end - start));
    start = end + 1;
    ASSERT_TRUE(parsed.has_value()) << parsed.error().message;
    EXPECT_EQ(parsed->frame, 42U);
    EXPECT_EQ(parsed->role, roles[i]);
    const Detection& want = boxes[i];
    const Detection& got = parsed->box;
    EXPECT_EQ(got.cls, want.cls);
    // %.4f: within half a unit of the fourth decimal.
    const std::initializer_list<std::pair<float, float>> fields{
        {got.x, want.x},         {got.y, want.y},           {got.z, want.z},     {got.length, want.length},
        {got.width, want.width}, {got.height, want.height}, {got.yaw, want.yaw}, {got.score, want.score}};
    for (const auto& [a, b] : fields) {
      EXPECT_NEAR(a, b, 5e-5F);
    }
  }
  // Values exact in binary with 4 decimals come back exactly.
  const auto first =
      parse_detection_line("frame 42 det vehicle 1.2500 -3.5000 0.0625 4.5000 1.8000 1.6000 0.7854 0.9000");
  ASSERT_TRUE(first.has_value());
  EXPECT_EQ(first->box.x, 1.25F);
  EXPECT_EQ(first->box.y, -3.5F);
  EXPECT_EQ(first->box.z, 0.0625F);
  // Trailing newline and extra spaces are tolerated.
  EXPECT_TRUE(parse_detection_line("frame 1  gt bicycle 0 0 0 1 1 1 0 0\r\n").has_value());
}

TEST(DetectionMetrics, DumpLinesRejectMalformedInput) {
  EXPECT_FALSE(parse_detection_line("# frame <index> det|gt|ignored").has_value());
  EXPECT_FALSE(parse_detection_line("").has_value());
  EXPECT_FALSE(parse_detection_line("frame 1 det vehicle 0 0 0 1 1 1 0").has_value());      // 11 fields
  EXPECT_FALSE(parse_detection_line("frame 1 det vehicle 0 0 0 1 1 1 0 0 9").has_value());  // 13
  EXPECT_FALSE(parse_detection_line("frame -1 det vehicle 0 0 0 1 1 1 0 0").has_value());
  EXPECT_FALSE(parse_detection_line("frame 1 box vehicle 0 0 0 1 1 1 0 0").has_value());
  EXPECT_FALSE(parse_detection_line("frame 1 det truck 0 0 0 1 1 1 0 0").has_value());
  EXPECT_FALSE(parse_detection_line("frame 1 det vehicle 0 0 0 1 1x 1 0 0").has_value());
  EXPECT_FALSE(parse_detection_line("fram 1 det vehicle 0 0 0 1 1 1 0 0").has_value());
  const auto err = parse_detection_line("frame 1 det truck 0 0 0 1 1 1 0 0");
  ASSERT_FALSE(err.has_value());
  EXPECT_NE(err.error().message.find("bad class"), std::string::npos);
}

TEST(DetectionMetrics, ClassNames) {
  EXPECT_EQ(detection_class_name(kVehicle), "vehicle");
  EXPECT_EQ(detection_class_name(kBicycle), "bicycle");
  EXPECT_EQ(detection_class_name(kPedestrian), "pedestrian");
  EXPECT_TRUE(detection_class_name(3).empty());
  EXPECT_TRUE(detection_class_name(-1).empty());
  EXPECT_EQ(to_string(BoxRole::kIgnored), "ignored");
}

}  // namespace
}  // namespace s2d::sim
