// status_macros.h — early-return helpers for absl::Status / absl::StatusOr.
//
// Debian's Abseil (20220623) ships no status macros; these follow the names used upstream.
#ifndef STARREF_CORE_STATUS_MACROS_H_
#define STARREF_CORE_STATUS_MACROS_H_

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define STARREF_CONCAT_INNER_(a, b) a##b
#define STARREF_CONCAT_(a, b) STARREF_CONCAT_INNER_(a, b)

// RETURN_IF_ERROR(expr): evaluates `expr` (an absl::Status) and returns it if it is not OK.
#define RETURN_IF_ERROR(expr)                                           \
  do {                                                                  \
    if (absl::Status starref_status_ = (expr); !starref_status_.ok()) { \
      return starref_status_;                                           \
    }                                                                   \
  } while (false)

// ASSIGN_OR_RETURN(lhs, expr): evaluates `expr` (an absl::StatusOr<T>); on error returns its
// status, otherwise moves the value into `lhs` (which may be a declaration, `auto x`).
#define ASSIGN_OR_RETURN(lhs, expr) ASSIGN_OR_RETURN_IMPL_(STARREF_CONCAT_(starref_statusor_, __LINE__), lhs, expr)

#define ASSIGN_OR_RETURN_IMPL_(statusor, lhs, expr) \
  auto statusor = (expr);                           \
  if (!statusor.ok()) return statusor.status();     \
  lhs = std::move(statusor).value()

#endif  // STARREF_CORE_STATUS_MACROS_H_
