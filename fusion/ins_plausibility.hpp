#pragma once
/// The INS is a trust boundary: a well-formed sentence (right checksum, every field in range) can
/// still describe a motion no roadheader makes (a 100 km climb, a half turn, 999 m/s between two
/// samples). Each navigation sample is checked against physical limits and against the previously
/// accepted samples before fusion sees it; a refused sample is not fed to the filter, and the
/// reason, the field, the value and the limit are kept for the message.
///
/// A refusal that persists (the INS really moved: a re-alignment, a new constant offset) forms a
/// chain of samples consistent with each other but not with the accepted track. The chain stays
/// refused until the caller, having checked it against the LiDAR fixes, accepts it
/// (accept_chain()); a sample consistent with the accepted track again ends the chain (the
/// disagreement was a spike, simply dropped).
///
/// After the INS was silent for restart_after_silence_s, a sample the accepted track does not
/// explain starts a new track (verdict.restarted): the INS restarted, or the motion across the gap
/// is not one the limits can check. The caller takes it up as an INS jump.
///
/// Pure and deterministic: no clock, no I/O, no allocation after construction.

#include <array>
#include <cstdint>
#include <string>

#include <Eigen/Core>

#include "fusion/ins_plausibility_params.hpp"
#include "fusion/ins_sample.hpp"

namespace rhpos::fusion {

/// Why a sample was refused: the field, the value it had, what was measured against the limit.
struct InsVerdict {
  InsRefusal reason = InsRefusal::kNone;
  const char* field = "";   ///< "latitude", "heading", "velocity", ...
  double value = 0;         ///< the field's value in the sample
  const char* value_unit = "";
  double measured = 0;      ///< the step, speed or mismatch compared with the limit
  double limit = 0;
  const char* unit = "";    ///< of measured and limit
  double dt_s = 0;          ///< to the sample compared with
  bool opened_chain = false;     ///< the sample starts a chain of refused samples
  bool restarted = false;        ///< accepted as the start of a new track after a silence (an INS jump)
  bool continued_chain = false;  ///< the sample is consistent with the open chain
  bool accepted() const { return reason == InsRefusal::kNone; }
};

/// One line naming the field, the value and the limit (no newline).
/// Allocates: for the log, not the data path.
std::string describe(const InsVerdict& v);

class InsPlausibility {
 public:
  explicit InsPlausibility(const InsPlausibilityParams& params = {}) : params_(params) {}

  /// Checks a usable sample (position and attitude present) with `t_s` newer than the last one.
  InsVerdict check(const InsSample& s);

  /// A chain of refused samples is open (the INS disagrees with the accepted track now).
  bool disputed() const { return chain_count_ > 0; }
  /// The chain has lasted step_confirm_s: a persistent step, for the fixes to confirm.
  bool step_persistent() const {
    return chain_count_ > 0 && chain_last_.t_s - chain_start_s_ >= params_.step_confirm_s;
  }
  /// How long the open chain has lasted (0 without one).
  double chain_age_s() const { return chain_count_ > 0 ? chain_last_.t_s - chain_start_s_ : 0.0; }
  /// The chain's attitude step from the accepted track (deg, largest of heading, pitch, roll).
  double chain_attitude_step_deg() const { return chain_attitude_step_deg_; }
  /// The persistent step was confirmed: the chain becomes the accepted track.
  void accept_chain();
  const InsPlausibilityParams& params() const { return params_; }

 private:
  /// A sample in the terms the checks use: local level position (m) from the first sample.
  struct Kept {
    double t_s = 0;
    double device_s = 0;  ///< the INS's own time (0: none)
    bool has_velocity = false;
    double heading_deg = 0, pitch_deg = 0, roll_deg = 0;
    double latitude_deg = 0, longitude_deg = 0, altitude_m = 0;
    Eigen::Vector3d p_m = Eigen::Vector3d::Zero();    ///< east, north, up
    Eigen::Vector3d v_mps = Eigen::Vector3d::Zero();  ///< east, north, up
    Eigen::Vector3d integral_m = Eigen::Vector3d::Zero();  ///< reported velocity integrated along the accepted track
  };
  Kept make(const InsSample& s);
  /// The time between two samples: the host clock, or the INS's own when samples arrived bunched
  /// (never more than a little past the host's: a lying device time must not widen the limits).
  static double span_s(double t_s, double device_s, double t0_s, double device0_s);
  static double dt_between(const Kept& k, const Kept& prev) { return span_s(k.t_s, k.device_s, prev.t_s, prev.device_s); }
  InsVerdict step_check(const Kept& k, const Kept& prev) const;
  /// How far `k` is from `ref` carried on by its velocity, in noise allowances (largest of
  /// position, velocity and attitude).
  double deviation(const Kept& k, const Kept& ref) const;
  InsVerdict window_check(const Kept& k) const;
  /// `k` with its velocity integral continued from the last accepted sample.
  Kept integrated(Kept k) const;
  void push_accepted(const Kept& k);
  /// `k` starts a new accepted track: chain and window dropped.
  InsVerdict restart(Kept k);

  InsPlausibilityParams params_;
  bool have_origin_ = false;
  double lat0_deg_ = 0, lon0_deg_ = 0, alt0_m_ = 0, east_m_per_deg_ = 0, north_m_per_deg_ = 0;
  bool have_accepted_ = false;
  Kept accepted_;  ///< the newest accepted sample
  /// Accepted samples of the consistency window, a ring, oldest at head_.
  static constexpr size_t kHistory = 512;
  struct WindowEntry {
    double t_s = 0, device_s = 0;
    Eigen::Vector3d p_m = Eigen::Vector3d::Zero(), integral_m = Eigen::Vector3d::Zero();
    bool has_velocity = false;
    double heading_deg = 0, pitch_deg = 0, roll_deg = 0;
  };
  std::array<WindowEntry, kHistory> window_{};
  size_t head_ = 0, count_ = 0;
  double integral_since_s_ = -1e300;  ///< the newest accepted sample without a velocity
  bool have_seen_ = false;
  double last_seen_s_ = 0;  ///< the newest sample checked, accepted or not
  size_t chain_count_ = 0;
  double chain_start_s_ = 0;
  double chain_attitude_step_deg_ = 0;
  Kept chain_last_;
};

}  // namespace rhpos::fusion
