// Shape: the dimensions of a tensor, stored inline (no heap) with a std::vector-like interface.
// Every Tensor carries one and tensors are copied on every op, so a heap-backed vector here was
// the main source of small allocations in a training step.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <initializer_list>

#include "libcore/base/error.hpp"

namespace histpol::ag {

class Shape {
 public:
  static constexpr size_t kMaxDims = 8;
  using value_type = int64_t;
  using iterator = int64_t*;
  using const_iterator = const int64_t*;
  using size_type = size_t;
  using reference = int64_t&;
  using const_reference = const int64_t&;

  Shape() = default;
  explicit Shape(size_t count, int64_t value = 0) {
    check(count);
    size_ = count;
    std::fill_n(dims_, count, value);
  }
  Shape(std::initializer_list<int64_t> dims) : Shape(dims.begin(), dims.end()) {}
  template <class It>
  Shape(It first, It last) {
    for (; first != last; ++first) push_back(static_cast<int64_t>(*first));
  }

  size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  int64_t& operator[](size_t i) { return dims_[i]; }
  const int64_t& operator[](size_t i) const { return dims_[i]; }
  int64_t& back() { return dims_[size_ - 1]; }
  const int64_t& back() const { return dims_[size_ - 1]; }
  iterator begin() { return dims_; }
  iterator end() { return dims_ + size_; }
  const_iterator begin() const { return dims_; }
  const_iterator end() const { return dims_ + size_; }

  void push_back(int64_t d) {
    check(size_ + 1);
    dims_[size_++] = d;
  }
  iterator insert(const_iterator pos, int64_t d) {
    check(size_ + 1);
    const size_t at = static_cast<size_t>(pos - dims_);
    std::copy_backward(dims_ + at, dims_ + size_, dims_ + size_ + 1);
    dims_[at] = d;
    ++size_;
    return dims_ + at;
  }
  // Inserts [first, last) before pos.
  template <class It>
  void insert(const_iterator pos, It first, It last) {
    size_t at = static_cast<size_t>(pos - dims_);
    for (; first != last; ++first) insert(dims_ + at++, static_cast<int64_t>(*first));
  }
  iterator erase(const_iterator pos) {
    const size_t at = static_cast<size_t>(pos - dims_);
    std::copy(dims_ + at + 1, dims_ + size_, dims_ + at);
    --size_;
    return dims_ + at;
  }

  friend bool operator==(const Shape& a, const Shape& b) {
    return a.size_ == b.size_ && std::equal(a.begin(), a.end(), b.begin());
  }
  friend bool operator!=(const Shape& a, const Shape& b) { return !(a == b); }

 private:
  static void check(size_t n) {
    if (n > kMaxDims) throw Error("tensors have at most 8 dimensions");
  }
  int64_t dims_[kMaxDims] = {};
  size_t size_ = 0;
};

}  // namespace histpol::ag
