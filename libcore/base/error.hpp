// The one error type histpol throws: a message plus where it happened (file, frame, field) and
// how to fix it. The CLI prints it once and exits 1.
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>

namespace histpol {

struct ErrorContext {
  std::string file;                   // path of the offending file, if any
  std::optional<int64_t> frame;       // frame index or timestamp_ms, if any
  std::string field;                  // array / key / column name, if any
  std::string hint;                   // how to fix it, if known
};

class Error : public std::runtime_error {
 public:
  explicit Error(std::string message, ErrorContext context = {});

  const std::string& message() const { return message_; }
  const ErrorContext& context() const { return context_; }

  // Returns a copy with missing context fields filled from `outer` (inner context wins).
  Error with_context(const ErrorContext& outer) const;

 private:
  static std::string format(const std::string& message, const ErrorContext& context);
  std::string message_;
  ErrorContext context_;
};

// Convenience builders that read well at the throw site.
inline ErrorContext in_file(std::string file) { return ErrorContext{std::move(file), {}, {}, {}}; }

}  // namespace histpol
