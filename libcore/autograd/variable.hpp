// Reverse-mode autodiff in the style of flashlight: a Var pairs a Tensor with an optional
// GradNode. Each op computes its result and, in the same place, a closure that adds gradients
// into its inputs. GradNodes hold only their inputs' GradNodes, never their data, so an input's
// data stays alive only if a closure captured it because a gradient formula needs it.
#pragma once

#include <cstddef>
#include <type_traits>
#include <memory>
#include <vector>

#include "libcore/autograd/small_alloc.hpp"
#include "libcore/autograd/tensor.hpp"

namespace histpol::ag {

struct GradNode;
using GradNodePtr = std::shared_ptr<GradNode>;

// An op's backward closure: receives the gradient of the op's output and the node (to reach
// its inputs via add_grad). Like a move-only std::function, but the closure lives in recycled
// memory (small_alloc), so building a graph of the same shape again allocates nothing.
class BackwardFn {
 public:
  BackwardFn() = default;
  BackwardFn(std::nullptr_t) {}  // NOLINT: implicit, like std::function
  template <class F>
    requires(!std::is_same_v<std::decay_t<F>, BackwardFn> &&
             !std::is_same_v<std::decay_t<F>, std::nullptr_t>)
  BackwardFn(F&& f) {  // NOLINT: implicit, like std::function
    using D = std::decay_t<F>;
    static_assert(alignof(D) <= 16, "closure over-aligned for small_alloc");
    object_ = new (small_alloc(sizeof(D))) D(std::forward<F>(f));
    call_ = [](void* o, const Tensor& g, GradNode& n) { (*static_cast<D*>(o))(g, n); };
    destroy_ = [](void* o) {
      static_cast<D*>(o)->~D();
      small_free(o, sizeof(D));
    };
  }
  BackwardFn(BackwardFn&& o) noexcept : object_(o.object_), call_(o.call_), destroy_(o.destroy_) {
    o.object_ = nullptr;
  }
  BackwardFn& operator=(BackwardFn&& o) noexcept {
    if (this != &o) {
      reset();
      object_ = o.object_, call_ = o.call_, destroy_ = o.destroy_;
      o.object_ = nullptr;
    }
    return *this;
  }
  BackwardFn& operator=(std::nullptr_t) {
    reset();
    return *this;
  }
  BackwardFn(const BackwardFn&) = delete;
  BackwardFn& operator=(const BackwardFn&) = delete;
  ~BackwardFn() { reset(); }

  explicit operator bool() const { return object_ != nullptr; }
  void operator()(const Tensor& grad_out, GradNode& self) const { call_(object_, grad_out, self); }

 private:
  void reset() {
    if (object_) destroy_(object_);
    object_ = nullptr;
  }
  void* object_ = nullptr;
  void (*call_)(void*, const Tensor&, GradNode&) = nullptr;
  void (*destroy_)(void*) = nullptr;
};

struct GradNode {
  Tensor grad;                       // accumulated d(loss)/d(output); undefined until reached
  // Null where an input needs no gradient.
  std::vector<GradNodePtr, RecyclingAllocator<GradNodePtr>> inputs;
  BackwardFn backward;               // empty for leaves
  bool grad_is_buffer = false;       // grad is a caller-owned buffer: always accumulate in place
  bool released = false;             // backward already ran and freed this node's closure
  uint64_t visit_epoch = 0;          // marks nodes seen by the current backward's traversal

  bool needs(size_t i) const { return i < inputs.size() && inputs[i] != nullptr; }
  // Adds `g` (shape of input i's data) into input i's gradient; see accumulate_grad.
  void add_grad(size_t i, Tensor g);
  // True when this node's gradient may be written in place (it is defined and nobody else
  // shares its storage, or it is a dedicated buffer).
  bool grad_writable() const {
    return grad.defined() && (grad_is_buffer || grad.shares_storage_alone());
  }
};

// Adds `g` into `node.grad`. The first contribution is adopted without a copy, even if its
// storage is shared (e.g. one gradient passed unchanged to both operands of an add): shared
// gradients are copy-on-write, so a later contribution then goes out of place instead of
// corrupting the other sharer.
void accumulate_grad(GradNode& node, Tensor g);

class Var {
 public:
  Var() = default;
  // A constant (no gradient) or a leaf that collects a gradient when requires_grad.
  explicit Var(Tensor data, bool requires_grad = false);

  const Tensor& data() const { return data_; }
  Tensor& data() { return data_; }
  const Shape& shape() const { return data_.shape(); }
  int64_t size(int64_t d) const { return data_.size(d); }
  int64_t ndim() const { return data_.ndim(); }
  int64_t numel() const { return data_.numel(); }
  DType dtype() const { return data_.dtype(); }
  bool defined() const { return data_.defined(); }
  double item() const { return data_.item(); }

  bool requires_grad() const { return node_ != nullptr; }
  const GradNodePtr& node() const { return node_; }
  // The accumulated gradient; undefined if backward never reached this Var.
  const Tensor& grad() const;
  // Points this leaf's gradient at `g` (e.g. a view into a flat gradient buffer), so backward
  // accumulates there directly.
  void set_grad_buffer(Tensor g);
  void zero_grad();
  // A Var sharing this data but cut from the graph.
  Var detach() const { return Var(data_, false); }

  // Backpropagates from this scalar (seed 1), or with an explicit seed of this Var's shape.
  // Gradients add into leaves' existing gradients; intermediate nodes are freed as they finish
  // unless retain_graph.
  void backward(bool retain_graph = false) const;
  void backward(const Tensor& seed, bool retain_graph = false) const;

  // Builds an op result: attaches `fn` when grad mode is on and any input requires a gradient.
  static Var make(Tensor out, std::initializer_list<const Var*> inputs, BackwardFn fn);
  static Var make(Tensor out, const std::vector<Var>& inputs, BackwardFn fn);

 private:
  Tensor data_;
  GradNodePtr node_;
};

bool grad_enabled();
// Disables graph construction in its scope (inference, optimizer updates).
class NoGradGuard {
 public:
  NoGradGuard();
  ~NoGradGuard();
  NoGradGuard(const NoGradGuard&) = delete;
  NoGradGuard& operator=(const NoGradGuard&) = delete;

 private:
  bool previous_;
};

}  // namespace histpol::ag

namespace histpol::ag {

// Lets a backward write straight into input i's gradient: `write(dst, accumulate)` must either
// overwrite dst (accumulate=false, fresh buffer) or add into it (accumulate=true, an existing
// gradient such as a view into a flat gradient buffer). Saves a temporary and an add pass for
// GEMM-shaped gradients.
template <class T, class Write>
void write_grad(GradNode& n, size_t i, const Shape& shape, Write write) {
  if (!n.needs(i)) return;
  GradNode& in = *n.inputs[i];
  if (in.grad_writable()) {
    write(in.grad.template data<T>(), true);
    return;
  }
  Tensor g = Tensor::empty(shape, dtype_of<T>());
  write(g.template data<T>(), false);
  accumulate_grad(in, std::move(g));
}

}  // namespace histpol::ag
