// Jacobian check (flashlight / dlib style): builds the full Jacobian of a function twice, by
// central finite differences on every input element and by backward with a one-hot seed on
// every output element, and compares them. Run it in float64.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "libcore/autograd/variable.hpp"

namespace histpol::ag {

struct GradcheckOptions {
  double eps = 1e-6;   // finite-difference step
  double atol = 1e-5;  // pass if |numeric - analytic| <= atol + rtol * |numeric|
  double rtol = 1e-3;
};

struct GradcheckResult {
  bool ok = true;
  double max_abs_error = 0;
  int64_t checked = 0;  // Jacobian entries compared
  std::string report;   // the worst entry, for test failure messages
};

// `leaves` are float64 Vars with requires_grad whose data `f` reads (captured by reference).
// Their data is perturbed in place and restored. `f` must be deterministic (fixed dropout seeds,
// eval mode or fixed masks).
GradcheckResult check_jacobian(const std::vector<Var>& leaves, const std::function<Var()>& f,
                               const GradcheckOptions& options = {});

}  // namespace histpol::ag
