// Formats an Error as "message [file: f, frame: n, field: x] (hint: ...)".
#include "libcore/base/error.hpp"

namespace histpol {

Error::Error(std::string message, ErrorContext context)
    : std::runtime_error(format(message, context)),
      message_(std::move(message)),
      context_(std::move(context)) {}

std::string Error::format(const std::string& message, const ErrorContext& context) {
  std::string out = message;
  std::string where;
  auto add = [&](const std::string& part) { where += (where.empty() ? "" : ", ") + part; };
  if (!context.file.empty()) add("file: " + context.file);
  if (context.frame) add("frame: " + std::to_string(*context.frame));
  if (!context.field.empty()) add("field: " + context.field);
  if (!where.empty()) out += " [" + where + "]";
  if (!context.hint.empty()) out += "; fix: " + context.hint;
  return out;
}

Error Error::with_context(const ErrorContext& outer) const {
  ErrorContext merged = context_;
  if (merged.file.empty()) merged.file = outer.file;
  if (!merged.frame) merged.frame = outer.frame;
  if (merged.field.empty()) merged.field = outer.field;
  if (merged.hint.empty()) merged.hint = outer.hint;
  return Error(message_, merged);
}

}  // namespace histpol
