// mmap-backed NPY reading.
#include "formats/npy/npy_mmap.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include "libcore/base/error.hpp"

namespace histpol::npy {

MappedArray::MappedArray(const std::filesystem::path& path) : path_(path) {
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) throw Error("cannot open array", ErrorContext{path.string(), {}, {}, "check the store is complete"});
  struct stat st{};
  ::fstat(fd, &st);
  length_ = static_cast<size_t>(st.st_size);
  void* p = length_ ? ::mmap(nullptr, length_, PROT_READ, MAP_PRIVATE, fd, 0) : MAP_FAILED;
  ::close(fd);
  if (p == MAP_FAILED) throw Error("cannot map array (empty file?)", in_file(path.string()));
  base_ = static_cast<const uint8_t*>(p);
  try {
    header_ = parse_header(std::span(base_, length_), path.string());
    if (header_.dtype.kind == Kind::kObject || header_.dtype.kind == Kind::kComplex)
      throw Error("expected a real-valued array, found " + header_.dtype.descr(), in_file(path.string()));
    if (header_.fortran_order && header_.shape.size() > 1)
      throw Error("store arrays must be C-order", in_file(path.string()));
    if (length_ - header_.data_offset != header_.data_bytes())
      throw Error("array data size " + std::to_string(length_ - header_.data_offset) + " != expected " +
                      std::to_string(header_.data_bytes()) + " bytes",
                  ErrorContext{path.string(), {}, {}, "the file is truncated; re-run ingest"});
  } catch (...) {
    ::munmap(const_cast<uint8_t*>(base_), length_);
    base_ = nullptr;
    throw;
  }
}

MappedArray::~MappedArray() {
  if (base_) ::munmap(const_cast<uint8_t*>(base_), length_);
}

MappedArray::MappedArray(MappedArray&& other) noexcept
    : path_(std::move(other.path_)), header_(std::move(other.header_)), base_(other.base_), length_(other.length_) {
  other.base_ = nullptr;
}

MappedArray& MappedArray::operator=(MappedArray&& other) noexcept {
  if (this != &other) {
    if (base_) ::munmap(const_cast<uint8_t*>(base_), length_);
    path_ = std::move(other.path_);
    header_ = std::move(other.header_);
    base_ = other.base_;
    length_ = other.length_;
    other.base_ = nullptr;
  }
  return *this;
}

int64_t MappedArray::row_size() const {
  int64_t n = 1;
  for (size_t i = 1; i < header_.shape.size(); ++i) n *= header_.shape[i];
  return n;
}

double MappedArray::at(int64_t flat_index) const {
  return element_to_double(data() + static_cast<size_t>(flat_index) * header_.dtype.itemsize, header_.dtype);
}

std::vector<double> MappedArray::row(int64_t i) const {
  if (header_.shape.empty() || i < 0 || i >= header_.shape[0])
    throw Error("row " + std::to_string(i) + " out of range", ErrorContext{path_.string(), i, {}, {}});
  const int64_t n = row_size();
  std::vector<double> out(static_cast<size_t>(n));
  for (int64_t j = 0; j < n; ++j) out[static_cast<size_t>(j)] = at(i * n + j);
  return out;
}

}  // namespace histpol::npy
