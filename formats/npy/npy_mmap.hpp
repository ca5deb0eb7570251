// Memory-mapped NPY arrays: opening a 10,000-frame episode touches only its header, and rows
// are paged in on demand.
#pragma once

#include <filesystem>

#include "formats/npy/npy.hpp"

namespace histpol::npy {

class MappedArray {
 public:
  explicit MappedArray(const std::filesystem::path& path);  // validates header and size
  ~MappedArray();
  MappedArray(MappedArray&& other) noexcept;
  MappedArray& operator=(MappedArray&& other) noexcept;
  MappedArray(const MappedArray&) = delete;
  MappedArray& operator=(const MappedArray&) = delete;

  const Header& header() const { return header_; }
  const std::vector<int64_t>& shape() const { return header_.shape; }
  const uint8_t* data() const { return base_ + header_.data_offset; }
  const std::filesystem::path& path() const { return path_; }

  // Row `i` of a C-order array (first axis), converted to double.
  std::vector<double> row(int64_t i) const;
  double at(int64_t flat_index) const;
  int64_t row_size() const;

 private:
  std::filesystem::path path_;
  Header header_;
  const uint8_t* base_ = nullptr;
  size_t length_ = 0;
};

}  // namespace histpol::npy
