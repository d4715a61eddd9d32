#pragma once
/// @file The paper's experiment in one process: the leader is given a
/// quintic move, both controllers run at the control rate against the
/// simulated rig, and the leader sends dx_fr to the follower at the link rate.
#include "icart/control/estimator.hpp"
#include "icart/experiment/config.hpp"

#include <string>
#include <vector>

namespace icart::experiment {

/// One logged instant (world frame; forces are the true coupling wrenches on
/// each robot, moved to the car centre).
struct LogRow {
  double t = 0.0;
  control::Vec3 x_d;     ///< the leader's reference (x_d, or x_d - c when improved)
  control::Vec3 x_ef;    ///< the follower's estimate of it
  control::Vec3 x;       ///< actual pose of the car centre
  control::Vec3 f_l;     ///< wrench on the leader
  control::Vec3 f_f;     ///< wrench on the follower
  control::Vec3 dx_fr;   ///< dx_fr as held by the follower
};

/// The figures the paper's experiment is judged by.
struct Summary {
  std::string mode;
  control::Vec3 final_pose;         ///< [m, m, rad]
  double shortfall_mm = 0.0;        ///< move length minus the distance travelled along it
  double final_error_mm = 0.0;      ///< |x_d(end) - x(end)| along the move
  double max_estimation_error_mm = 0.0;    ///< max |r - x_ef| along the move
  double final_estimation_error_mm = 0.0;  ///< at the end of the run
  double leader_force_N = 0.0;      ///< mean force on the leader along the move, middle window
  double follower_force_N = 0.0;    ///< same for the follower
  double max_internal_force_N = 0.0;  ///< max |f_l - f_f| / 2 (translation)
  double friction_N = 0.0;          ///< rolling friction of the assembly (config)
  double compliance_shortfall_mm = 0.0;  ///< F_fr / K along the move: the no-compensation prediction
  double reference_shift_mm = 0.0;  ///< improved: mean |c| along the move, middle window
  bool converged = true;            ///< false if the run was aborted by a safety limit
  std::string abort_reason;
  double abort_time = 0.0;
  double sim_time_s = 0.0;
  double wall_time_s = 0.0;
  double real_time_factor = 0.0;
};

struct Result {
  Summary summary;
  std::vector<LogRow> log;  ///< at config.log_rate (empty if not asked for)
};

/// Accumulates the Summary's figures tick by tick. The in-process run and
/// `icart-experiment --processes` both feed it, so the two are judged by the
/// same formulas.
class SummaryBuilder {
 public:
  /// What one control period contributes (world frame, the truth).
  struct Tick {
    double t = 0.0;
    control::Vec3 reference;  ///< the leader's reference r
    control::Vec3 x_ef;       ///< the follower's estimate
    control::Vec3 car;        ///< actual car-centre pose
    control::Vec3 f_l, f_f;   ///< wrench on each robot at the car centre
    control::Vec3 shift;      ///< the leader's reference shift c (improved)
  };

  SummaryBuilder(const ExperimentConfig& config, control::Compensation mode);

  /// Adds one period. Returns false once a safety limit (internal force,
  /// estimation error, a non-finite pose) has been passed; the run stops.
  bool add(const Tick& tick);
  /// Records an abort for another reason (e.g. an agent stopped or died).
  void abort(double t, const std::string& reason);
  /// The figures, with the car's final pose and the number of periods run.
  Summary finish(const control::Vec3& final_car, long ticks_run) const;

 private:
  double along(const control::Vec3& v) const { return v.head<2>().dot(dir_); }

  ExperimentConfig cfg_;
  Summary s_;
  control::Vec2 dir_;
  double t_mid0_, t_mid1_;
  double sum_fl_ = 0.0, sum_ff_ = 0.0, sum_shift_ = 0.0;
  long n_mid_ = 0;
  Tick last_{};
};

/// Runs the experiment. Throws std::invalid_argument on an inconsistent config.
Result run(const ExperimentConfig& config, control::Compensation mode, bool keep_log = true);

/// The summary as one JSON object (keys documented in docs/experiment.md).
std::string summaryJson(const Summary& s);

/// CSV time series (header + one row per log entry).
void writeCsv(const std::string& path, const std::vector<LogRow>& log);
/// An SVG figure laid out like the paper's Figs. 9 and 10.
void writeSvg(const std::string& path, const std::vector<LogRow>& log, const std::string& title);

}  // namespace icart::experiment
