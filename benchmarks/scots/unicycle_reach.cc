// The reference reach-avoid problem of the unicycle, solved by SCOTS v0.2.
//
// This file is ours; SCOTS v0.2 (Rungger and Zamani, BSD-3) is not shipped:
// benchmarks/synthesis.py --scots DIR compiles this file against DIR/src/*.hh.
// The problem is tests/data/reference/README.md's, scaled to SIZE x SIZE m:
// eta 0.05, tau 0.3 s, v in {0, 0.1, .., 1}, w in {-1.5, .., 1.5}, the exact
// flow, the growth bound r_xy += r_th |v| tau, the obstacle box and the target
// box at the same relative positions.
//
// usage: unicycle_reach SIZE OUT.bin
// prints "ABSTRACTION s", "SYNTHESIS s", "TRANSITIONS n", "PEAK_KB kb";
// writes the value function as uint16 [theta][y][x], 65535 where unreachable.
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <limits>
#include <vector>

#include <sys/resource.h>

#include "UniformGrid.hh"
#include "TransitionFunction.hh"
#include "Abstraction.hh"
#include "GameSolver.hh"

using state_type = std::array<double, 3>;
using input_type = std::array<double, 2>;
using abs_type = scots::abs_type;

static const double tau = 0.3;

static double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s SIZE OUT.bin\n", argv[0]);
    return 2;
  }
  const double s = std::atof(argv[1]);
  const double pi = 3.141592653589793;
  state_type s_lb = {{0.0, 0.0, -pi}}, s_ub = {{s, s, pi}}, s_eta = {{0.05, 0.05, 0.05}};
  scots::UniformGrid ss(3, s_lb, s_ub, s_eta);
  input_type i_lb = {{0.0, -1.5}}, i_ub = {{1.0, 1.5}}, i_eta = {{0.1, 0.1}};
  scots::UniformGrid is(2, i_lb, i_ub, i_eta);

  // exact flow in its sinc form (zonoenv.dynamics.displacement)
  auto post = [](state_type& x, const input_type& u) {
    double half = u[1] * (0.5 * tau);
    double sinc = half != 0.0 ? std::sin(half) / half : 1.0;
    double d = (u[0] * tau) * sinc;
    double mid = x[2] + half;
    x[0] = x[0] + d * std::cos(mid);
    x[1] = x[1] + d * std::sin(mid);
    x[2] = x[2] + u[1] * tau;
  };
  auto radius = [](state_type& r, const state_type&, const input_type& u) {
    double grow = r[2] * std::abs(u[0]) * tau;
    r[0] = r[0] + grow;
    r[1] = r[1] + grow;
  };
  const double ox0 = 0.4 * s, ox1 = 0.6 * s, oy0 = 0.3 * s, oy1 = 0.7 * s;
  const double tx0 = 0.8 * s, tx1 = 0.95 * s, ty0 = 0.8 * s, ty1 = 0.95 * s;
  auto avoid = [&](const abs_type& idx) {
    state_type x;
    ss.itox(idx, x);
    double c = 0.05 / 2.0 + 1e-10;
    return ox0 - c <= x[0] && x[0] <= ox1 + c && oy0 - c <= x[1] && x[1] <= oy1 + c;
  };
  auto target = [&](const abs_type& idx) {
    state_type x;
    ss.itox(idx, x);
    return tx0 <= x[0] - 0.025 && x[0] + 0.025 <= tx1 && ty0 <= x[1] - 0.025 &&
           x[1] + 0.025 <= ty1;
  };

  auto t0 = std::chrono::steady_clock::now();
  scots::TransitionFunction tf;
  scots::Abstraction<state_type, input_type> abs(ss, is);
  abs.verbose_off();
  abs.compute_gb(tf, post, radius, avoid);
  double t_abs = seconds_since(t0);

  t0 = std::chrono::steady_clock::now();
  std::vector<double> value;
  scots::WinningDomain win = scots::solve_reachability_game(tf, target, avoid, value);
  double t_syn = seconds_since(t0);

  std::vector<std::uint16_t> out(value.size());
  for (size_t i = 0; i < value.size(); i++)
    out[i] = std::isinf(value[i]) ? 65535 : static_cast<std::uint16_t>(value[i]);
  std::FILE* f = std::fopen(argv[2], "wb");
  if (!f || std::fwrite(out.data(), sizeof(std::uint16_t), out.size(), f) != out.size()) {
    std::fprintf(stderr, "cannot write %s\n", argv[2]);
    return 1;
  }
  std::fclose(f);
  struct rusage usage;
  getrusage(RUSAGE_SELF, &usage);
  std::cout << "ABSTRACTION " << t_abs << "\nSYNTHESIS " << t_syn << "\nTRANSITIONS "
            << tf.get_no_transitions() << "\nPEAK_KB " << usage.ru_maxrss << std::endl;
  return 0;
}
