#pragma once
/// Guidance as rhposd publishes it (docs/guidance.md): the design built once from the
/// configuration, then, for every published pose and the newest boom reading, the machine's and the
/// cutting head's place against the design. Pure and deterministic: the ESKF thread and
/// `rhpos replay` call the same evaluate() on the same inputs.

#include <array>
#include <cstdint>
#include <optional>
#include <string>

#include "fusion/guidance/alignment.hpp"
#include "fusion/guidance/boom.hpp"
#include "fusion/guidance/cross_section.hpp"
#include "fusion/guidance/design_params.hpp"
#include "fusion/guidance/guidance.hpp"
#include "fusion/frames.hpp"
#include "fusion/pose.hpp"

namespace rhpos::fusion::guidance {

/// Status bits of the guidance outputs (Modbus register 200, CAN frame base+9 RHPOS_GuidanceStatus).
enum GuidanceStatusBits : uint32_t {
  kGuidanceValid = 1u << 0,         ///< the pose is fused valid and within the design's ends
  kGuidanceBeyondDesign = 1u << 1,  ///< before the design's start or past its end (measured on its end tangents)
  kGuidanceHeadValid = 1u << 2,     ///< the head figures come from a fresh, in-range boom reading on a valid pose
  kGuidanceBoomStale = 1u << 3,     ///< no boom reading, or the newest is older than boom.max_age_s
  kGuidanceBoomOutOfRange = 1u << 4,  ///< the newest boom reading is outside the boom's configured travel
  kGuidanceConfigured = 1u << 5,    ///< a design is configured (design.enabled)
  kGuidanceBoomConfigured = 1u << 6,  ///< a boom is configured (boom.enabled)
  kGuidanceNoSection = 1u << 7,     ///< no cross-section configured: no profile distance
  kGuidanceHeadBeyondDesign = 1u << 8,  ///< the head is before the design's start or past its end
  kGuidanceBoomNoRate = 1u << 9,    ///< the boom's rate is not known (one reading, or readings out of step): no head
};

/// One guidance record, trivially copyable (it goes through the outputs' seqlock). NaN where a
/// figure is not known (no design, no boom reading).
struct GuidanceOutput {
  double t_s = 0;        ///< the pose's time
  uint64_t sequence = 0; ///< the pose's sequence
  uint32_t status = 0;   ///< GuidanceStatusBits
  Guidance point;        ///< the published point's chainage, offsets, deviations, predictions
  double head_x_m = 0, head_y_m = 0, head_z_m = 0;  ///< the head's centre in T
  double head_chainage_m = 0, head_lateral_m = 0, head_vertical_m = 0;
  double head_profile_distance_m = 0;  ///< the head's cutting edge from the design profile, positive: overbreak
  double head_std_x_m = 0, head_std_y_m = 0, head_std_z_m = 0;
  double head_chainage_std_m = 0, head_lateral_std_m = 0, head_vertical_std_m = 0, head_profile_distance_std_m = 0;
  double boom_age_s = -1;  ///< age of the boom reading used, -1: none
};

/// A boom reading as it came, with when.
struct TimedBoomReading {
  BoomReading reading;
  double t_s = 0;  ///< the daemon clock when it was taken
  /// The controller wrote a reading outside the boom's travel (refused): the boom is not where the
  /// last good reading says.
  bool out_of_range = false;
};

/// The newest boom readings: the head is placed at the pose's time by the rate of the last two
/// (a boom slewing 15 deg/s moves 0.75 deg between readings at 20 Hz: 6 cm at the head).
struct BoomTrack {
  TimedBoomReading newest;
  TimedBoomReading previous;  ///< the latest reading at least the minimum interval before `newest`
  int count = 0;              ///< 0: none; 1: no rate (no such `previous`); 2: a rate
  /// Takes a reading. The rate spans `newest` and the latest reading at least `min_interval_s`
  /// before it (a rate over two writes coalesced on the wire would be noise over nothing); the
  /// last kRecent readings are kept for that, so writes more than about 300 Hz apart give none. A
  /// reading after a refused one starts afresh: the refused one says where the boom was not.
  /// Two readings closer than this give no rate (a controller's writes coalesced on the wire).
  static constexpr double kMinRateInterval_s = 0.01;
  void take(const TimedBoomReading& r, double min_interval_s = kMinRateInterval_s) {
    if (r.out_of_range || (recent_count_ > 0 && recent_[(recent_at_ + kRecent - 1) % kRecent].out_of_range))
      recent_count_ = 0;
    recent_[recent_at_] = r;
    recent_at_ = (recent_at_ + 1) % kRecent;
    if (recent_count_ < kRecent) ++recent_count_;
    newest = r;
    count = 1;
    for (size_t k = 2; k <= recent_count_; ++k) {
      const TimedBoomReading& earlier = recent_[(recent_at_ + kRecent - k) % kRecent];
      if (r.t_s - earlier.t_s >= min_interval_s) {
        previous = earlier;
        count = 2;
        break;
      }
    }
  }

 private:
  static constexpr size_t kRecent = 4;
  std::array<TimedBoomReading, kRecent> recent_{};
  size_t recent_at_ = 0, recent_count_ = 0;
};

class Guide {
 public:
  /// Nothing when the design (if enabled) or the cross-section does not build; `error` names it
  /// (the configuration's validation has normally refused such a file already).
  /// `reference_B_m`: the published point in the body frame (body.reference_point_m);
  /// `attitude_sigma_deg`: the std of the INS attitude in T (fusion.fix_attitude_sigma_deg), used
  /// for a pose that carries no attitude std of its own (FusedPose::yaw_std_deg 0).
  static std::optional<Guide> build(const DesignParams& design, const BoomParams& boom,
                                    const Eigen::Vector3d& reference_B_m, double attitude_sigma_deg,
                                    std::string& error);

  bool configured() const { return plan_.has_value(); }
  /// Guidance for `pose` with the boom readings taken so far (nullptr or count 0: none), at daemon
  /// time `now_s`.
  GuidanceOutput evaluate(const FusedPose& pose, const BoomTrack* boom, double now_s) const;
  /// Whether a reading lies within the boom's configured travel.
  bool in_range(const BoomReading& r) const;

 private:
  Guide() = default;
  DesignParams design_;
  BoomParams boom_;
  Eigen::Vector3d reference_B_m_ = Eigen::Vector3d::Zero();
  double attitude_sigma_rad_ = 0;
  double attitude_std_rad(double pose_std_deg) const {
    return pose_std_deg > 0 ? pose_std_deg * kDegToRad : attitude_sigma_rad_;
  }
  std::optional<HorizontalAlignment> plan_;
  std::optional<VerticalProfile> profile_;
  std::optional<CrossSection> section_;
};

/// guidance.csv, as `rhpos replay` writes it (docs/formats.md; replay_evaluation_test ties this header
/// to the documented table): the header and one row, angles in
/// degrees, lengths in metres (no newline; returns what snprintf returns).
inline constexpr const char* kGuidanceCsvHeader =
    "t_out,sequence,t,status,chainage,lateral,vertical,heading_dev,pitch_dev,pred_lateral,pred_vertical,"
    "std_chainage,std_lateral,std_vertical,std_heading_dev,std_pitch_dev,head_x,head_y,head_z,head_chainage,"
    "head_lateral,head_vertical,head_profile_distance,std_head_x,std_head_y,std_head_z,std_head_lateral,"
    "std_head_vertical,std_head_profile_distance,boom_age";
int format_guidance_row(char* buf, size_t size, double t_out_s, const GuidanceOutput& g);

}  // namespace rhpos::fusion::guidance
