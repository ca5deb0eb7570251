// The tape: gradient accumulation, topological ordering and the backward sweep.
#include "libcore/autograd/variable.hpp"

#include <atomic>

namespace histpol::ag {
namespace {
thread_local bool t_grad_enabled = true;
}  // namespace

bool grad_enabled() { return t_grad_enabled; }
NoGradGuard::NoGradGuard() : previous_(t_grad_enabled) { t_grad_enabled = false; }
NoGradGuard::~NoGradGuard() { t_grad_enabled = previous_; }

void accumulate_grad(GradNode& node, Tensor g) {
  if (!node.grad.defined()) {
    node.grad = std::move(g);
    return;
  }
  if (node.grad.numel() != g.numel()) {
    throw Error("gradient of shape " + shape_str(g.shape()) + " added to " +
                shape_str(node.grad.shape()));
  }
  if (node.grad_writable()) {
    node.grad.add_(g);
  } else if (g.shares_storage_alone()) {
    g.add_(node.grad);  // out of place, reusing the temporary
    node.grad = g.reshape(node.grad.shape());
  } else {
    Tensor sum = node.grad.clone();
    sum.add_(g);
    node.grad = std::move(sum);
  }
}

void GradNode::add_grad(size_t i, Tensor g) {
  if (needs(i)) accumulate_grad(*inputs[i], std::move(g));
}

Var::Var(Tensor data, bool requires_grad) : data_(std::move(data)) {
  if (requires_grad) node_ = std::allocate_shared<GradNode>(RecyclingAllocator<GradNode>());
}

const Tensor& Var::grad() const {
  static const Tensor kUndefined;
  return node_ ? node_->grad : kUndefined;
}

void Var::set_grad_buffer(Tensor g) {
  if (!node_) throw Error("set_grad_buffer on a Var that does not require a gradient");
  if (g.numel() != data_.numel() || g.dtype() != data_.dtype()) {
    throw Error("gradient buffer " + shape_str(g.shape()) + " does not match " +
                shape_str(data_.shape()));
  }
  node_->grad = g.reshape(data_.shape());
  node_->grad_is_buffer = true;
}

void Var::zero_grad() {
  if (!node_ || !node_->grad.defined()) return;
  if (node_->grad_writable()) {
    node_->grad.fill(0.0);
  } else {
    node_->grad = Tensor::zeros(node_->grad.shape(), node_->grad.dtype());  // copy-on-write
  }
}

void Var::backward(bool retain_graph) const {
  if (data_.numel() != 1) {
    throw Error("backward() without a seed needs a scalar, got " + shape_str(data_.shape()));
  }
  backward(Tensor::full(data_.shape(), 1.0, data_.dtype()), retain_graph);
}

void Var::backward(const Tensor& seed, bool retain_graph) const {
  if (!node_) throw Error("backward on a Var that does not require a gradient");
  if (node_->released) {
    throw Error("backward through a graph that was already freed",
                ErrorContext{{}, {}, {}, "pass retain_graph = true to the earlier backward"});
  }
  // Iterative post-order DFS: deep graphs (long sequences of ops) must not overflow the stack.
  // `order` holds owning pointers: releasing a node's inputs below may drop the last other
  // reference to a node that has yet to run.
  // Visited marks live in the nodes (an epoch per traversal), so the sort allocates no set.
  static std::atomic<uint64_t> epochs{0};
  const uint64_t epoch = ++epochs;
  // Reused across calls (capacity kept, contents cleared before returning), so a repeated
  // backward allocates nothing.
  thread_local std::vector<GradNodePtr> order;
  thread_local std::vector<std::pair<GradNodePtr, size_t>> stack;
  order.clear();
  stack.clear();
  stack.emplace_back(node_, 0);
  node_->visit_epoch = epoch;
  while (!stack.empty()) {
    auto& top = stack.back();
    if (top.second < top.first->inputs.size()) {
      GradNodePtr child = top.first->inputs[top.second++];
      if (child && child->visit_epoch != epoch) {
        child->visit_epoch = epoch;
        stack.emplace_back(std::move(child), 0);
      }
    } else {
      order.push_back(std::move(top.first));
      stack.pop_back();
    }
  }
  NoGradGuard no_grad;  // backward closures build no graph of their own
  accumulate_grad(*node_, seed.clone());  // the caller keeps its seed
  for (auto it = order.rbegin(); it != order.rend(); ++it) {
    GradNode* node = it->get();
    if (!node->backward || !node->grad.defined()) continue;
    node->backward(node->grad, *node);
    // An intermediate gradient is consumed once; a retained graph starts the next backward
    // from nothing, as torch does.
    node->grad = Tensor();
    if (!retain_graph) {
      // Frees saved activations and this node's gradient as soon as they are consumed.
      node->backward = nullptr;
      node->inputs.clear();
      node->released = true;
    }
  }
  order.clear();  // drop this graph's nodes now, not at the next backward
}

Var Var::make(Tensor out, std::initializer_list<const Var*> inputs, BackwardFn fn) {
  Var result(std::move(out), false);
  if (!t_grad_enabled) return result;
  bool any = false;
  for (const Var* v : inputs) any = any || v->requires_grad();
  if (!any) return result;
  auto node = std::allocate_shared<GradNode>(RecyclingAllocator<GradNode>());
  node->inputs.reserve(inputs.size());
  for (const Var* v : inputs) node->inputs.push_back(v->node_);
  node->backward = std::move(fn);
  result.node_ = std::move(node);
  return result;
}

Var Var::make(Tensor out, const std::vector<Var>& inputs, BackwardFn fn) {
  Var result(std::move(out), false);
  if (!t_grad_enabled) return result;
  bool any = false;
  for (const Var& v : inputs) any = any || v.requires_grad();
  if (!any) return result;
  auto node = std::allocate_shared<GradNode>(RecyclingAllocator<GradNode>());
  node->inputs.reserve(inputs.size());
  for (const Var& v : inputs) node->inputs.push_back(v.node_);
  node->backward = std::move(fn);
  result.node_ = std::move(node);
  return result;
}

}  // namespace histpol::ag
