// Fisher's exact test from the hypergeometric distribution of a's count given the margins.
#include "libcore/sim/significance.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "libcore/base/error.hpp"

namespace histpol::sim {
namespace {

double log_choose(int n, int k) { return std::lgamma(n + 1.0) - std::lgamma(k + 1.0) - std::lgamma(n - k + 1.0); }

}  // namespace

FisherTest fisher_exact(int a_hits, int a_n, int b_hits, int b_n) {
  if (a_n < 0 || b_n < 0 || a_hits < 0 || b_hits < 0 || a_hits > a_n || b_hits > b_n)
    throw Error("fisher_exact: counts must satisfy 0 <= hits <= n (got " + std::to_string(a_hits) + "/" + std::to_string(a_n) + " and " +
                std::to_string(b_hits) + "/" + std::to_string(b_n) + ")");
  const int hits = a_hits + b_hits, n = a_n + b_n;
  const int lo = std::max(0, hits - b_n), hi = std::min(hits, a_n);
  // P(a's count = k | margins) for every feasible k.
  std::vector<double> p(static_cast<size_t>(hi - lo + 1));
  const double log_total = log_choose(n, hits);
  for (int k = lo; k <= hi; ++k) p[static_cast<size_t>(k - lo)] = std::exp(log_choose(a_n, k) + log_choose(b_n, hits - k) - log_total);
  const double observed = p[static_cast<size_t>(a_hits - lo)];
  FisherTest t{0, 0, 0};
  for (int k = lo; k <= hi; ++k) {
    const double pk = p[static_cast<size_t>(k - lo)];
    // Tables as likely as the observed one count as "as extreme"; the relative tolerance keeps
    // rounding in the log-gamma terms from splitting ties (R uses the same 1e-7).
    if (pk <= observed * (1 + 1e-7)) t.two_sided += pk;
    if (k >= a_hits) t.greater += pk;
    if (k <= a_hits) t.less += pk;
  }
  t.two_sided = std::min(1.0, t.two_sided);
  t.greater = std::min(1.0, t.greater);
  t.less = std::min(1.0, t.less);
  return t;
}

}  // namespace histpol::sim
