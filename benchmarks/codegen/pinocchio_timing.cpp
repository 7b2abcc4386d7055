// Times Pinocchio's rnea, crba, computeCoriolisMatrix, computeGeneralizedGravity and
// computeJointTorqueRegressor (the regressor of the inertial parameters) on a set of
// states, the way benchmarks/codegen/timing.c times the generated code (the methodology is in the
// docstring of benchmarks/codegen/pinocchio_cpp.py, which builds and runs this program).
//
//     pinocchio_timing MODEL STATES BUDGET_S N_OUTPUTS [OUT_JSON]
//
// MODEL: a pinocchio::Model written by Model::saveToBinary; STATES: int64 S, int64 nv, then q
// (S*nq float64, nq the model's: nv + 1 with a free flyer, whose configuration holds a quaternion),
// v and a (S*nv float64 each), row-major, in Pinocchio's coordinates; the file's size is checked
// against the model's nq.  Writes JSON to OUT_JSON (or stdout): the timings of each function, the
// loop overhead and the outputs at the first N_OUTPUTS states.  On an error: one line on stderr,
// exit status 2.

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/serialization.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace
{
  using Clock = std::chrono::steady_clock;
  using Vectors = std::vector<Eigen::VectorXd>;

  constexpr std::size_t MIN_PASSES = 3;
  constexpr std::size_t MAX_PASSES = 1000;
  constexpr std::size_t MIN_CHUNKS = 5;

  struct Timing
  {
    double batch_us = 0, batch_median_us = 0, single_us = 0;
    std::size_t repeats = 0, single_chunks = 0, single_calls_per_chunk = 0;
  };

  double seconds_since(Clock::time_point start)
  {
    return std::chrono::duration<double>(Clock::now() - start).count();
  }

  // The accumulated output entries are printed at the end, so no timed call can be dropped.
  double accumulated = 0.0;

  // What the loop costs without a function: a call the compiler cannot see through (noipa keeps GCC
  // from learning the body across the call) that reads the state and writes a global, as the timed
  // functions read the state and write data.
  volatile double touched;
#if defined(__GNUC__) && !defined(__clang__)
  __attribute__((noipa))
#else
  __attribute__((noinline))
#endif
  double empty_call(const Eigen::VectorXd & q, const Eigen::VectorXd &, const Eigen::VectorXd &)
  {
    touched = q[0];
    return q[0];
  }

  template<typename Call>
  Timing measure(Call call, std::size_t S, double budget_s)
  {
    for (std::size_t k = 0; k < S; ++k)
      accumulated += call(k);

    std::vector<double> passes;
    const Clock::time_point batch_start = Clock::now();
    while (passes.size() < MIN_PASSES
           || (passes.size() < MAX_PASSES && seconds_since(batch_start) < budget_s))
    {
      double sum = 0.0;
      const Clock::time_point start = Clock::now();
      for (std::size_t k = 0; k < S; ++k)
        sum += call(k);
      passes.push_back(seconds_since(start) / double(S));
      accumulated += sum;
    }

    Timing t;
    t.repeats = passes.size();
    t.batch_us = 1e6 * *std::min_element(passes.begin(), passes.end());
    std::vector<double> sorted(passes);
    std::sort(sorted.begin(), sorted.end());
    const std::size_t m = sorted.size();
    t.batch_median_us = 1e6 * (m % 2 ? sorted[m / 2] : 0.5 * (sorted[m / 2 - 1] + sorted[m / 2]));

    // A chunk lasts about a tenth of the budget, so that the minimum is taken over >= 5 chunks
    // each long enough for the clock's resolution not to matter.
    const double per_call_s = std::max(t.batch_us * 1e-6, 1e-9);
    t.single_calls_per_chunk = std::max<std::size_t>(1, std::size_t(budget_s / 10.0 / per_call_s));
    double best = INFINITY;
    const Clock::time_point single_start = Clock::now();
    while (t.single_chunks < MIN_CHUNKS || seconds_since(single_start) < budget_s)
    {
      double sum = 0.0;
      const Clock::time_point start = Clock::now();
      for (std::size_t i = 0; i < t.single_calls_per_chunk; ++i)
        sum += call(0);
      best = std::min(best, seconds_since(start) / double(t.single_calls_per_chunk));
      accumulated += sum;
      ++t.single_chunks;
    }
    t.single_us = 1e6 * best;
    return t;
  }

  void read_states(const std::string & path, std::size_t nq, std::size_t nv, Vectors & q, Vectors & v, Vectors & a)
  {
    std::ifstream in(path, std::ios::binary | std::ios::ate);
    if (!in)
      throw std::runtime_error("cannot open the state file " + path);
    const std::streamoff bytes = in.tellg();
    in.seekg(0);
    std::int64_t header[2];
    in.read(reinterpret_cast<char *>(header), sizeof header);
    if (!in || header[0] < 1 || header[1] < 1)
      throw std::runtime_error("the state file " + path + " has no valid header (int64 S >= 1, int64 nv >= 1)");
    if (std::size_t(header[1]) != nv)
      throw std::runtime_error(
        "the state file has nv = " + std::to_string(header[1]) + ", the model nv = " + std::to_string(nv));
    const std::size_t S = std::size_t(header[0]);
    const std::streamoff expected = std::streamoff(sizeof header + S * (nq + 2 * nv) * sizeof(double));
    if (bytes != expected)
      throw std::runtime_error("the state file " + path + " has " + std::to_string(bytes) + " bytes, not the "
                               + std::to_string(expected) + " of S = " + std::to_string(S) + " states of q (nq = "
                               + std::to_string(nq) + "), v and a (nv = " + std::to_string(nv) + ")");
    for (auto [block, size] : {std::pair{&q, nq}, std::pair{&v, nv}, std::pair{&a, nv}})
    {
      block->assign(S, Eigen::VectorXd(size));
      for (Eigen::VectorXd & x : *block)
        in.read(reinterpret_cast<char *>(x.data()), std::streamsize(size * sizeof(double)));
    }
    if (!in)
      throw std::runtime_error("the state file " + path + " is shorter than S*(nq + 2*nv) doubles");
  }

  void write_number(std::ostream & out, double x)
  {
    if (!std::isfinite(x))
    {
      out << "null";
      return;
    }
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, "%.17g", x);
    out << buffer;
  }

  // Row-major, as numpy reads it back.
  void write_matrix(std::ostream & out, const Eigen::MatrixXd & x)
  {
    out << '[';
    for (Eigen::Index i = 0; i < x.rows(); ++i)
      for (Eigen::Index j = 0; j < x.cols(); ++j)
      {
        if (i || j)
          out << ',';
        write_number(out, x(i, j));
      }
    out << ']';
  }

  void write_timing(std::ostream & out, const Timing & t, std::size_t S)
  {
    out << "{\"batch_us\":";
    write_number(out, t.batch_us);
    out << ",\"batch_median_us\":";
    write_number(out, t.batch_median_us);
    out << ",\"single_us\":";
    write_number(out, t.single_us);
    out << ",\"batch_states\":" << S << ",\"repeats\":" << t.repeats
        << ",\"single_chunks\":" << t.single_chunks
        << ",\"single_calls_per_chunk\":" << t.single_calls_per_chunk << '}';
  }
} // namespace

int main(int argc, char ** argv)
{
  if (argc < 5 || argc > 6)
  {
    std::cerr << "usage: " << argv[0] << " MODEL STATES BUDGET_S N_OUTPUTS [OUT_JSON]\n";
    return 2;
  }
  try
  {
    pinocchio::Model model;
    model.loadFromBinary(argv[1]);
    pinocchio::Data data(model);
    const std::size_t nq = std::size_t(model.nq), nv = std::size_t(model.nv);
    Vectors qs, vs, as;
    read_states(argv[2], nq, nv, qs, vs, as);
    const std::size_t S = qs.size();
    const double budget_s = std::stod(argv[3]);
    const std::size_t n_outputs = std::min<std::size_t>(S, std::stoul(argv[4]));

    // Outputs first, each function from a fresh call, so that Python can check this build.
    std::vector<Eigen::VectorXd> taus, gs;
    std::vector<Eigen::MatrixXd> Ms, Cs, Ys;
    for (std::size_t k = 0; k < n_outputs; ++k)
    {
      taus.push_back(pinocchio::rnea(model, data, qs[k], vs[k], as[k]));
      pinocchio::crba(model, data, qs[k]);
      data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
      Ms.push_back(data.M);
      Cs.push_back(pinocchio::computeCoriolisMatrix(model, data, qs[k], vs[k]));
      gs.push_back(pinocchio::computeGeneralizedGravity(model, data, qs[k]));
      Ys.push_back(pinocchio::computeJointTorqueRegressor(model, data, qs[k], vs[k], as[k]));
    }

    const Timing overhead = measure(
      [&](std::size_t k) { return empty_call(qs[k], vs[k], as[k]); }, S, budget_s);
    const Timing rnea = measure(
      [&](std::size_t k) {
        pinocchio::rnea(model, data, qs[k], vs[k], as[k]);
        return data.tau[0];
      },
      S, budget_s);
    const Timing crba = measure(
      [&](std::size_t k) {
        pinocchio::crba(model, data, qs[k]);
        return data.M(0, 0);
      },
      S, budget_s);
    const Timing coriolis = measure(
      [&](std::size_t k) {
        pinocchio::computeCoriolisMatrix(model, data, qs[k], vs[k]);
        return data.C(0, 0);
      },
      S, budget_s);
    const Timing gravity = measure(
      [&](std::size_t k) {
        pinocchio::computeGeneralizedGravity(model, data, qs[k]);
        return data.g[0];
      },
      S, budget_s);
    const Timing regressor = measure(
      [&](std::size_t k) {
        pinocchio::computeJointTorqueRegressor(model, data, qs[k], vs[k], as[k]);
        return data.jointTorqueRegressor(0, data.jointTorqueRegressor.cols() - 1);
      },
      S, budget_s);

    std::ostringstream out;
    out << "{\"pinocchio_version\":\"" << PINOCCHIO_VERSION << "\",\"eigen_version\":\""
        << EIGEN_WORLD_VERSION << '.' << EIGEN_MAJOR_VERSION << '.' << EIGEN_MINOR_VERSION
        << "\",\"simd\":\"" << Eigen::SimdInstructionSetsInUse() << "\",\"S\":" << S << ",\"nq\":" << nq
        << ",\"nv\":" << nv
        << ",\"budget_s\":";
    write_number(out, budget_s);
    out << ",\"loop_overhead_us\":";
    write_number(out, overhead.batch_us);
    out << ",\"functions\":{\"rnea\":";
    write_timing(out, rnea, S);
    out << ",\"crba\":";
    write_timing(out, crba, S);
    out << ",\"computeCoriolisMatrix\":";
    write_timing(out, coriolis, S);
    out << ",\"computeGeneralizedGravity\":";
    write_timing(out, gravity, S);
    out << ",\"computeJointTorqueRegressor\":";
    write_timing(out, regressor, S);
    out << "},\"outputs\":{";
    const std::pair<const char *, std::function<void(std::size_t)>> fields[] = {
      {"rnea", [&](std::size_t k) { write_matrix(out, taus[k].transpose()); }},
      {"crba", [&](std::size_t k) { write_matrix(out, Ms[k]); }},
      {"computeCoriolisMatrix", [&](std::size_t k) { write_matrix(out, Cs[k]); }},
      {"computeGeneralizedGravity", [&](std::size_t k) { write_matrix(out, gs[k].transpose()); }},
      {"computeJointTorqueRegressor", [&](std::size_t k) { write_matrix(out, Ys[k]); }}};
    bool first = true;
    for (const auto & field : fields)
    {
      out << (first ? "" : ",") << '"' << field.first << "\":[";
      first = false;
      for (std::size_t k = 0; k < n_outputs; ++k)
      {
        if (k)
          out << ',';
        field.second(k);
      }
      out << ']';
    }
    out << "},\"sink\":";
    write_number(out, accumulated);
    out << "}\n";

    if (argc == 6)
    {
      std::ofstream file(argv[5]);
      file << out.str();
      if (!file)
        throw std::runtime_error(std::string("cannot write ") + argv[5]);
    }
    else
      std::cout << out.str();
  }
  catch (const std::exception & e)
  {
    std::cerr << "pinocchio_timing: " << e.what() << '\n';
    return 2;
  }
  return 0;
}
