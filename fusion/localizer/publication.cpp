#include "fusion/localizer/publication.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace rhpos::fusion {

Publication::Publication(const PublicationParams& params, uint64_t sequence_base)
    : ins_silence_ns_(static_cast<int64_t>(std::llround(params.ins_timeout_s * 1e9))),
      valid_max_age_s_(params.valid_max_age_s),
      stale_period_ns_(std::max<int64_t>(1, static_cast<int64_t>(std::llround(1e9 / params.ins_rate_hz)))),
      sequence_(sequence_base) {}

void Publication::publish(const FusedPose& pose, int64_t now_ns, bool lidar_in_dispute) {
  last_ = pose;
  if (lidar_in_dispute) last_.status = (last_.status & ~kStatusFusedValid) | kStatusDegraded;
  const double age_s = static_cast<double>(now_ns) * 1e-9 - pose.t_s;
  if ((last_.status & kStatusFusedValid) && age_s > valid_max_age_s_) {
    // Nor are the INS's samples arriving as they should, or the pose would not be this old.
    last_.status = (last_.status & ~(kStatusFusedValid | kStatusInsOk)) | kStatusDegraded;
    ++aged_;
  }
  last_.sequence = ++sequence_;
  published_ = last_;
  any_ = true;
  last_publish_ns_ = now_ns;
}

void Publication::on_fix_pose(const FusedPose& pose, int64_t now_ns, bool lidar_in_dispute) {
  publish(pose, now_ns, lidar_in_dispute);
}

void Publication::on_new_pose(const FusedPose& newest, int64_t now_ns, bool lidar_in_dispute) {
  publish(newest, now_ns, lidar_in_dispute);
  last_fresh_ns_ = now_ns;
}

int64_t Publication::next_stale_ns() const {
  if (!any_) return std::numeric_limits<int64_t>::max();
  // Strictly past the silence, and one period after the last publication.
  return std::max(last_fresh_ns_ + ins_silence_ns_ + 1, last_publish_ns_ + stale_period_ns_);
}

bool Publication::on_idle(int64_t now_ns) {
  if (!any_ || now_ns < next_stale_ns()) return false;
  FusedPose stale = last_;
  stale.status &= ~(kStatusFusedValid | kStatusInsOk | kStatusLidarFixFresh | kStatusLidarOnly);
  stale.status |= kStatusDegraded;
  if (stale.fix_age_s >= 0) stale.fix_age_s += static_cast<double>(now_ns - last_fresh_ns_) * 1e-9;
  stale.sequence = ++sequence_;
  published_ = stale;
  last_publish_ns_ = now_ns;
  return true;
}

int format_output_row(char* buf, size_t size, double t_out_s, const FusedPose& p) {
  return std::snprintf(buf, size, "%.6f,%llu,%.6f,%.6f,%.6f,%.6f,%.5f,%.5f,%.5f,%.6f,%.6f,%.6f,%u,%d,%.4f", t_out_s,
                       static_cast<unsigned long long>(p.sequence), p.t_s, p.x_m, p.y_m, p.z_m, p.yaw_deg,
                       p.pitch_deg, p.roll_deg, p.std_x_m, p.std_y_m, p.std_z_m, p.status, p.target_id, p.fix_age_s);
}

}  // namespace rhpos::fusion
