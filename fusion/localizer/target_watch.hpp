#pragma once
/// Rig health, the target's half (docs/commissioning.md): a surveyed target that was pushed (by the
/// boom, a rock, a person) while the machine stood. The fixes assume each target sits where it was
/// surveyed, so a pushed target shows as the machine moving while the INS says it stands.
///
/// While the INS says the body stands (its mean velocity over the last `standstill_window_s` below
/// `standstill_mps`, and its heading turned less than `standstill_deg`), the fixes of each target are
/// watched: once the body has stood `settle_s`, the median of the fixes' body positions over the
/// next `window_s` is the anchor (taken only when those fixes agree: their spread under half the
/// threshold, or no more than their own std explains); after it, the median over the last `window_s` moving farther than `threshold_m` from
/// the anchor, and beyond chance (chi-square 3 dof at p = 0.001 with both medians' std from the
/// fixes' own), for `confirm_s` flags the target disturbed. Far from a target, where a fix has two
/// lines on it and centimetres of std, it takes a larger push. The flag stays until acknowledged
/// (the controller, Modbus register 103) or a new localizer is built (a reload: a re-survey); the
/// anchors start again whenever the body moves. Pure and deterministic.

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace rhpos::fusion {

struct TargetWatchParams {
  bool enabled = true;
  double threshold_m = 0.03;        ///< fusion.target_disturbed_m
  double standstill_mps = 0.01;     ///< INS mean velocity over the window below this: standing
  double standstill_deg = 0.05;     ///< and its heading change below this
  double standstill_window_s = 1.0;
  double settle_s = 1.0;            ///< standing this long before the anchor is taken
  double window_s = 1.0;            ///< fixes over this long give a median
  double confirm_s = 1.0;           ///< beyond the threshold this long: disturbed
  int min_fixes = 5;                ///< fixes a median needs
};

class TargetWatch {
 public:
  TargetWatch() = default;
  /// Watches the first kMaxWatched surveyed targets (a tunnel surveys far fewer in reach).
  static constexpr size_t kMaxWatched = 32;
  TargetWatch(const TargetWatchParams& params, size_t targets)
      : params_(params), watches_(targets < kMaxWatched ? targets : kMaxWatched) {}

  /// An accepted INS sample: the body's position, its velocity in T when the INS reports one
  /// (GGA does not), and its attitude.
  void on_ins(double t_s, const Eigen::Vector3d& p_T_B_m, const Eigen::Vector3d* v_T_mps,
              const Eigen::Quaterniond& q_T_B);
  /// A fix of target `index` (survey order): the body origin in T it implies with the target where
  /// surveyed. Gate-refused fixes count too: a pushed target's fixes are refused.
  void on_fix(double t_s, size_t index, const Eigen::Vector3d& p_T_B_m, const Eigen::Vector3d& std_m);
  /// The controller acknowledged: every flag is cleared and the anchors start again.
  void acknowledge();

  /// Bit k: survey target k flagged disturbed.
  uint32_t disturbed_mask() const { return mask_; }
  bool standing() const { return standing_; }
  /// Targets flagged since start (each flag once until acknowledged).
  uint64_t flags() const { return flags_; }
  /// The last flagged target's shift (anchor to the fixes' median, m), for the log.
  double last_shift_m() const { return last_shift_m_; }

 private:
  /// A fixed ring: the data path allocates nothing once constructed.
  template <typename T, size_t N>
  struct Ring {
    std::array<T, N> items{};
    size_t first = 0, count = 0;
    void clear() { first = count = 0; }
    void push(const T& v) {
      if (count == N) pop();
      items[(first + count++) % N] = v;
    }
    void pop() {
      first = (first + 1) % N;
      --count;
    }
    const T& operator[](size_t i) const { return items[(first + i) % N]; }
    const T& front() const { return items[first]; }
  };
  struct Fix {
    double t_s = 0;
    Eigen::Vector3d p_m = Eigen::Vector3d::Zero();
    Eigen::Vector3d var_m2 = Eigen::Vector3d::Zero();
  };
  struct Watch {
    Ring<Fix, 64> fixes;  ///< a window of fixes: 10-20 at the LiDAR's 10 Hz
    bool anchored = false;
    Eigen::Vector3d anchor_m = Eigen::Vector3d::Zero();
    Eigen::Vector3d anchor_var_m2 = Eigen::Vector3d::Zero();
    double beyond_since_s = -1;
  };
  struct InsPoint {
    double t_s = 0;
    Eigen::Vector3d p_m = Eigen::Vector3d::Zero();
    Eigen::Vector3d v_mps = Eigen::Vector3d::Zero();
    bool has_velocity = false;
    double yaw_rad = 0;
  };
  void restart_anchors();
  /// The per-axis median of the fixes over the last window_s ending at t; false with too few.
  /// `var_m2`: the median's variance per axis, pi/2 times the fixes' mean variance over their count.
  /// `spread_m`: the largest interquartile range of an axis; `fix_std_m`: the fixes' rms std over the
  /// axes, what that spread should be about (1.35 of it for Gaussian fixes).
  bool median(const Ring<Fix, 64>& fixes, double t_s, Eigen::Vector3d& out, Eigen::Vector3d& var_m2,
              double& spread_m, double& fix_std_m) const;

  TargetWatchParams params_;
  std::vector<Watch> watches_;
  Ring<InsPoint, 1024> ins_;  ///< the standstill window: up to 1000 Hz of INS for a second
  bool standing_ = false;
  double standing_since_s_ = 0;
  uint32_t mask_ = 0;
  uint64_t flags_ = 0;
  double last_shift_m_ = 0;
};

}  // namespace rhpos::fusion
