// Full-Jacobian comparison of backward against central differences.
#include "libcore/autograd/gradcheck.hpp"

#include <cmath>
#include <sstream>

namespace histpol::ag {

GradcheckResult check_jacobian(const std::vector<Var>& leaves, const std::function<Var()>& f,
                               const GradcheckOptions& options) {
  for (const Var& v : leaves) {
    if (v.dtype() != DType::kF64 || !v.requires_grad()) {
      throw Error("check_jacobian: leaves must be float64 and require a gradient");
    }
  }
  const Tensor y0 = f().data();
  const int64_t n_out = y0.numel();
  int64_t n_in = 0;
  for (const Var& v : leaves) n_in += v.numel();

  // numeric[j][i] = d y_j / d x_i by central differences.
  std::vector<std::vector<double>> numeric(n_out, std::vector<double>(n_in));
  int64_t col = 0;
  {
    NoGradGuard no_grad;
    for (const Var& leaf : leaves) {
      double* x = const_cast<Var&>(leaf).data().data<double>();
      for (int64_t i = 0; i < leaf.numel(); ++i, ++col) {
        const double saved = x[i];
        x[i] = saved + options.eps;
        const Tensor yp = f().data().clone();  // outputs may be views of x
        x[i] = saved - options.eps;
        const Tensor ym = f().data().clone();
        x[i] = saved;
        for (int64_t j = 0; j < n_out; ++j) {
          numeric[j][col] = (yp.at(j) - ym.at(j)) / (2 * options.eps);
        }
      }
    }
  }

  GradcheckResult result;
  std::ostringstream worst;
  double worst_excess = -1;
  for (int64_t j = 0; j < n_out; ++j) {
    for (const Var& leaf : leaves) const_cast<Var&>(leaf).zero_grad();
    Var y = f();
    if (!y.requires_grad()) throw Error("check_jacobian: output does not depend on the leaves");
    Tensor seed = Tensor::zeros(y.shape(), DType::kF64);
    seed.data<double>()[j] = 1.0;
    y.backward(seed);
    int64_t c = 0;
    for (size_t l = 0; l < leaves.size(); ++l) {
      const Tensor& g = leaves[l].grad();
      for (int64_t i = 0; i < leaves[l].numel(); ++i, ++c) {
        const double analytic = g.defined() ? g.at(i) : 0.0;
        const double num = numeric[j][c];
        const double err = std::abs(analytic - num);
        const double excess = err - (options.atol + options.rtol * std::abs(num));
        result.max_abs_error = std::max(result.max_abs_error, err);
        result.checked++;
        if (excess > worst_excess) {
          worst_excess = excess;
          worst.str("");
          worst << "output " << j << ", leaf " << l << " element " << i << ": analytic "
                << analytic << " vs numeric " << num;
        }
        if (excess > 0) result.ok = false;
      }
    }
  }
  for (const Var& leaf : leaves) const_cast<Var&>(leaf).zero_grad();
  result.report = worst.str();
  return result;
}

}  // namespace histpol::ag
