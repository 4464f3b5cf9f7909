// retry_hint.h — how a refusal that will pass by itself says when to try again: its message ends
// with "; retry in S s" (a principal over its sample rate, a session whose lease another server
// holds). One spelling for the server that writes it and for the clients that read it (the gRPC
// client's backoff, HTTP's Retry-After).
#ifndef STARREF_CORE_RETRY_HINT_H_
#define STARREF_CORE_RETRY_HINT_H_

#include <optional>
#include <string>

#include "absl/strings/string_view.h"

namespace starref {

// "; retry in 0.250 s".
std::string RetryInSuffix(double seconds);

// The S of a message that ends in RetryInSuffix(S); nullopt for any other message.
std::optional<double> RetryHintSeconds(absl::string_view message);

}  // namespace starref

#endif  // STARREF_CORE_RETRY_HINT_H_
