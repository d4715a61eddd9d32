#include "icart/control/pair_loop.hpp"

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <complex>
#include <limits>
#include <optional>
#include <stdexcept>
#include <utility>

namespace icart::control::loop {

namespace {

using Eigen::MatrixXcd;
using Eigen::MatrixXd;
using Eigen::VectorXcd;
using cplx = std::complex<double>;

constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();

/// A linear system written the way a block diagram reads: states (each an
/// integrator whose derivative is a sum of terms) and signals (each a sum
/// of terms over states and other signals). Opening the loop at a signal
/// gives its consumers an input instead and reads the signal back.
class Builder {
 public:
  struct Ref {
    bool is_state = true;
    int index = 0;
  };
  using Terms = std::vector<std::pair<Ref, double>>;

  struct System {
    MatrixXd A, B, C, D;  // one input, one output (B, C, D empty when not opened)
  };

  Ref state() {
    rows_x_.emplace_back();
    return {true, static_cast<int>(rows_x_.size()) - 1};
  }
  Ref signal() {
    rows_y_.emplace_back();
    return {false, static_cast<int>(rows_y_.size()) - 1};
  }
  void derivative(Ref x, Terms t) { rows_x_.at(static_cast<std::size_t>(x.index)) = std::move(t); }
  void define(Ref y, Terms t) { rows_y_.at(static_cast<std::size_t>(y.index)) = std::move(t); }

  /// The state-space form, with the signal `opened` (if any) as the cut.
  System build(std::optional<int> opened) const {
    const auto nx = static_cast<Eigen::Index>(rows_x_.size()), ny = static_cast<Eigen::Index>(rows_y_.size());
    MatrixXd axx = MatrixXd::Zero(nx, nx), axy = MatrixXd::Zero(nx, ny), bx = MatrixXd::Zero(nx, 1);
    MatrixXd cyx = MatrixXd::Zero(ny, nx), dyy = MatrixXd::Zero(ny, ny), ey = MatrixXd::Zero(ny, 1);
    auto fill = [&](const Terms& terms, Eigen::Index row, MatrixXd& to_x, MatrixXd& to_y, MatrixXd& to_w) {
      for (const auto& [ref, gain] : terms) {
        if (ref.is_state)
          to_x(row, ref.index) += gain;
        else if (opened && ref.index == *opened)
          to_w(row, 0) += gain;
        else
          to_y(row, ref.index) += gain;
      }
    };
    for (Eigen::Index i = 0; i < nx; ++i) fill(rows_x_[static_cast<std::size_t>(i)], i, axx, axy, bx);
    for (Eigen::Index i = 0; i < ny; ++i) fill(rows_y_[static_cast<std::size_t>(i)], i, cyx, dyy, ey);
    const MatrixXd s = (MatrixXd::Identity(ny, ny) - dyy).inverse();
    System sys;
    sys.A = axx + axy * s * cyx;
    if (opened) {
      sys.B = bx + axy * s * ey;
      sys.C = s.row(*opened) * cyx;
      sys.D = s.row(*opened) * ey;
    }
    return sys;
  }

 private:
  std::vector<Terms> rows_x_, rows_y_;
};

using Ref = Builder::Ref;

/// e^{-s tau} as its (2, 2) Pade approximant, in controllable canonical
/// form: (s^2 - 6/tau s + 12/tau^2) / (s^2 + 6/tau s + 12/tau^2). Returns
/// the delayed signal (the input itself when tau is 0).
Ref delayed(Builder& b, Ref in, double tau) {
  const Ref out = b.signal();
  if (tau <= 0.0) {
    b.define(out, {{in, 1.0}});
    return out;
  }
  const double d1 = 6.0 / tau, d0 = 12.0 / (tau * tau);
  const Ref x1 = b.state(), x2 = b.state();
  b.derivative(x1, {{x2, 1.0}});
  b.derivative(x2, {{x1, -d0}, {x2, -d1}, {in, 1.0}});
  // y = u + (n1 - d1) x2 + (n0 - d0) x1 with n1 = -d1, n0 = d0.
  b.define(out, {{in, 1.0}, {x2, -2.0 * d1}});
  return out;
}

/// One robot's base: velocity command -> delay -> caster lag -> velocity,
/// integrated to a position.
struct Base {
  Ref command, velocity, position;
};

Base base(Builder& b, const PairAxis& p) {
  Base out;
  out.command = b.signal();
  const Ref late = delayed(b, out.command, p.control_delay_s);
  if (p.caster_lag_s > 0.0) {
    out.velocity = b.state();
    b.derivative(out.velocity, {{late, 1.0 / p.caster_lag_s}, {out.velocity, -1.0 / p.caster_lag_s}});
  } else {
    out.velocity = late;
  }
  out.position = b.state();
  b.derivative(out.position, {{out.velocity, 1.0}});
  return out;
}

/// The coupling of one robot: the force at the car centre on the robot,
/// and the deflection its own sensor reads.
struct Coupling {
  Ref force, deflection;
};

Coupling coupling(Builder& b, const PairAxis& p, Ref xc, Ref vc, const Base& r) {
  Coupling c{b.signal(), b.signal()};
  b.define(c.force, {{xc, p.coupling_k}, {r.position, -p.coupling_k}, {vc, p.coupling_c}, {r.velocity, -p.coupling_c}});
  const double tc = p.sensed_c / p.sensed_k;
  b.define(c.deflection, {{xc, 1.0}, {r.position, -1.0}, {vc, tc}, {r.velocity, -tc}});
  return c;
}

/// M e'' + D e' + K e = f: the motion error and its rate.
struct Impedance {
  Ref error, rate;
};

Impedance impedance(Builder& b, const PairAxis& p, Ref force) {
  Impedance m{b.state(), b.state()};
  b.derivative(m.error, {{m.rate, 1.0}});
  b.derivative(m.rate, {{force, 1.0 / p.impedance_m},
                        {m.rate, -p.impedance_d / p.impedance_m},
                        {m.error, -p.impedance_k / p.impedance_m}});
  return m;
}

/// G(s) = (a s + b) / s^2 on input u: w' = b u, x' = a u + w. Returns x and
/// the signal x' (what the target's rate carries).
struct Estimator {
  Ref estimate, rate;
};

Estimator estimator(Builder& b, const PairAxis& p, Ref u) {
  const Ref w = b.state();
  Estimator e{b.state(), b.signal()};
  b.derivative(w, {{u, p.estimator_b}});
  b.define(e.rate, {{u, p.estimator_a}, {w, 1.0}});
  b.derivative(e.estimate, {{e.rate, 1.0}});
  return e;
}

/// The signals where the loop may be opened.
struct Cuts {
  Ref leader_force, follower_force, leader_base, follower_base, estimator, link;
  int index(BreakPoint p) const {
    switch (p) {
      case BreakPoint::kLeaderForce: return leader_force.index;
      case BreakPoint::kFollowerForce: return follower_force.index;
      case BreakPoint::kLeaderBase: return leader_base.index;
      case BreakPoint::kFollowerBase: return follower_base.index;
      case BreakPoint::kEstimator: return estimator.index;
      case BreakPoint::kLink: return link.index;
    }
    return 0;
  }
};

/// The whole axis (x_d = 0: the loop around its operating point).
Cuts build_pair(Builder& b, const PairAxis& p) {
  const Ref xc = b.state(), vc = b.state();
  const Base lb = base(b, p), fb = base(b, p);
  const Coupling lc = coupling(b, p, xc, vc, lb), fc = coupling(b, p, xc, vc, fb);
  b.derivative(xc, {{vc, 1.0}});
  b.derivative(vc, {{lc.force, -1.0 / p.mass}, {fc.force, -1.0 / p.mass}});
  const Impedance li = impedance(b, p, lc.force), fi = impedance(b, p, fc.force);

  // The leader: r = x_d - c = -c; dx_fr = 2 x - r - H r with x = its base
  // plus the deflection it reads; target = r + dx_l.
  const Ref r = b.signal(), r_rate = b.signal();
  const Ref dx_fr = b.signal(), uh = b.signal();
  const Estimator h = estimator(b, p, uh);  // the leader's copy of H: u = r - H r
  b.define(uh, {{r, 1.0}, {h.estimate, -1.0}});
  b.define(dx_fr, {{lb.position, 2.0}, {lc.deflection, 2.0}, {r, -1.0}, {h.estimate, -1.0}});
  if (p.improved) {
    const Ref c = b.state(), c_rate = b.signal();
    b.define(c_rate, {{dx_fr, 0.5 / p.improved_tau_s}, {c, -1.0 / p.improved_tau_s}});
    b.derivative(c, {{c_rate, 1.0}});
    b.define(r, {{c, -1.0}});
    b.define(r_rate, {{c_rate, -1.0}});
  } else {
    b.define(r, {});
    b.define(r_rate, {});
  }
  b.define(lb.command, {{r_rate, 1.0}, {li.rate, 1.0}, {r, p.tracker_kp}, {li.error, p.tracker_kp},
                        {lb.position, -p.tracker_kp}});

  // The follower: u = 2 (dx_f [+ deflection]) - dx_fr as received; x_ef = G u;
  // target = x_ef + dx_f.
  const Ref received = delayed(b, dx_fr, p.link_delay_s);
  const Ref u = b.signal();
  Builder::Terms u_terms{{fi.error, 2.0}, {received, -1.0}};
  if (p.count_deflection) u_terms.push_back({fc.deflection, 2.0});
  b.define(u, u_terms);
  const Estimator g = estimator(b, p, u);
  b.define(fb.command, {{g.rate, 1.0}, {fi.rate, 1.0}, {g.estimate, p.tracker_kp}, {fi.error, p.tracker_kp},
                        {fb.position, -p.tracker_kp}});
  return {lc.force, fc.force, lb.command, fb.command, u, received};
}

cplx frequency_response(const Builder::System& s, double omega) {
  const auto n = s.A.rows();
  const MatrixXcd m = cplx(0.0, omega) * MatrixXcd::Identity(n, n) - s.A.cast<cplx>();
  const VectorXcd x = m.partialPivLu().solve(s.B.cast<cplx>().col(0));
  return (s.C.cast<cplx>() * x)(0) + s.D(0, 0);
}

int unstable_poles(const MatrixXd& a) {
  const Eigen::EigenSolver<MatrixXd> es(a, false);
  int n = 0;
  for (const auto& p : es.eigenvalues())
    if (p.real() > 1e-9) ++n;
  return n;
}

}  // namespace

std::string_view break_point_name(BreakPoint p) noexcept {
  switch (p) {
    case BreakPoint::kLeaderForce: return "leader force";
    case BreakPoint::kFollowerForce: return "follower force";
    case BreakPoint::kLeaderBase: return "leader base";
    case BreakPoint::kFollowerBase: return "follower base";
    case BreakPoint::kEstimator: return "estimator";
    case BreakPoint::kLink: return "link";
  }
  return "?";
}

Margins margins_from_samples(const std::vector<double>& omega, const std::vector<Response>& l) {
  if (omega.size() != l.size() || omega.size() < 2) throw std::invalid_argument("margins: need matching samples");
  Margins m;
  m.gain_margin_db = kInf;
  m.phase_margin_deg = kInf;
  m.delay_margin_s = kInf;
  m.gain_reduction_margin_db = kInf;
  // Phase unwrapped along the grid.
  std::vector<double> mag(l.size()), phase(l.size());
  for (std::size_t i = 0; i < l.size(); ++i) {
    mag[i] = std::hypot(l[i].re, l[i].im);
    phase[i] = std::atan2(l[i].im, l[i].re);
    if (i > 0) {
      while (phase[i] - phase[i - 1] > kPi) phase[i] -= 2.0 * kPi;
      while (phase[i] - phase[i - 1] < -kPi) phase[i] += 2.0 * kPi;
    }
  }
  for (std::size_t i = 1; i < l.size(); ++i) {
    const double lw0 = std::log(omega[i - 1]), lw1 = std::log(omega[i]);
    // Gain crossover: |L| passes 1 (linear in log |L| over log omega).
    const double g0 = std::log(mag[i - 1]), g1 = std::log(mag[i]);
    if ((g0 > 0.0) != (g1 > 0.0)) {
      const double t = g0 / (g0 - g1);
      const double w = std::exp(lw0 + t * (lw1 - lw0));
      const double ph = phase[i - 1] + t * (phase[i] - phase[i - 1]);
      // The phase margin is the phase's distance, either way, from the
      // nearest odd multiple of pi (where L would be -1); the delay margin
      // the lag that turns it there (a delay only lags).
      const double pm = std::abs(std::remainder(ph + kPi, 2.0 * kPi));
      const double pm_deg = pm * 180.0 / kPi;
      if (pm_deg < m.phase_margin_deg) {
        m.phase_margin_deg = pm_deg;
        m.gain_crossover_hz = w / (2.0 * kPi);
      }
      const double lag = ph + kPi - 2.0 * kPi * std::floor((ph + kPi) / (2.0 * kPi));  // in [0, 2 pi)
      if (lag / w < m.delay_margin_s) m.delay_margin_s = lag / w;
    }
    // Phase crossover: the phase passes an odd multiple of pi.
    const double k0 = std::floor((phase[i - 1] + kPi) / (2.0 * kPi)), k1 = std::floor((phase[i] + kPi) / (2.0 * kPi));
    if (k0 != k1) {
      const double target = (std::max(k0, k1)) * 2.0 * kPi - kPi;
      const double t = (target - phase[i - 1]) / (phase[i] - phase[i - 1]);
      const double lg = g0 + t * (g1 - g0);
      const double gm_db = -20.0 * lg / std::log(10.0);
      if (gm_db >= 0.0 && gm_db < m.gain_margin_db) {
        m.gain_margin_db = gm_db;
        m.phase_crossover_hz = std::exp(lw0 + t * (lw1 - lw0)) / (2.0 * kPi);
      }
      if (gm_db < 0.0) m.gain_reduction_margin_db = std::min(m.gain_reduction_margin_db, -gm_db);
    }
  }
  return m;
}

LoopReport analyse(const PairAxis& p) {
  if (!(p.mass > 0 && p.impedance_m > 0 && p.impedance_k > 0 && p.coupling_k > 0 && p.sensed_k > 0))
    throw std::invalid_argument("pair loop: masses and stiffnesses must be positive");
  Builder b;
  const Cuts cuts = build_pair(b, p);
  LoopReport rep;
  const Builder::System closed = b.build(std::nullopt);
  rep.states = static_cast<int>(closed.A.rows());
  const Eigen::EigenSolver<MatrixXd> es(closed.A, false);
  rep.max_real_part = -kInf;
  for (const auto& pole : es.eigenvalues()) {
    rep.poles.push_back(pole);
    rep.max_real_part = std::max(rep.max_real_part, pole.real());
    if (std::abs(pole.imag()) > 1e-9) rep.min_damping = std::min(rep.min_damping, -pole.real() / std::abs(pole));
  }
  rep.stable = rep.max_real_part < 0.0;
  for (const BreakPoint at : kBreakPoints) {
    const Builder::System open = b.build(cuts.index(at));
    Margins m = margins_of(
        [&](double w) {
          const cplx t = frequency_response(open, w);
          return Response{-t.real(), -t.imag()};
        },
        1e-3, 2e3, 3000);
    m.at = at;
    m.open_loop_unstable_poles = unstable_poles(open.A);
    rep.margins.push_back(m);
  }
  return rep;
}

}  // namespace icart::control::loop
