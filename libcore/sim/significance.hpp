// Whether two policies' rates differ by more than chance: Fisher's exact test on a 2x2 table of
// successes and failures. Twenty trials per policy separate 80 % from 10 %, but not 40 % from
// 35 %; docs/results.md reports these p-values beside the rates (`histpol deploy --compare`).
#pragma once

namespace histpol::sim {

struct FisherTest {
  double two_sided = 1;  // tables as or less likely than the observed one (R's fisher.test)
  double greater = 1;    // P(a's count >= observed): the alternative that a's rate is higher
  double less = 1;       // P(a's count <= observed): the alternative that a's rate is lower
};

// a_hits of a_n against b_hits of b_n. Throws on counts outside 0 <= hits <= n.
FisherTest fisher_exact(int a_hits, int a_n, int b_hits, int b_n);

}  // namespace histpol::sim
