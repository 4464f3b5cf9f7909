// access.h — who is calling and what they may do (design §9). A bearer token names a
// principal with a role, through the --tokens file, which holds only SHA-256 hashes of the
// tokens. A session belongs to the principal that created it: `writer`s and `admin`s create, feed
// and delete their own sessions, `reader`s read and watch the sessions that list them, and
// `admin`s also read and delete every session. A session a principal may not see does not exist
// for it (NOT_FOUND).
#ifndef STARREF_SERVER_ACCESS_H_
#define STARREF_SERVER_ACCESS_H_

#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "starref/v1/starref.pb.h"

namespace starref {

enum class Role { kReader, kWriter, kAdmin };

struct Principal {
  std::string name;
  Role role = Role::kReader;
  // Where the call came from, for the audit log: "gRPC ipv4:ADDR:PORT" or "HTTP ADDR:PORT".
  std::string peer;
};

// Lowercase hex SHA-256 (OpenSSL's libcrypto).
std::string Sha256Hex(absl::string_view data);

// The --tokens file: `PRINCIPAL ROLE SHA256HEX` a line, `#` comments, blank lines ignored.
class TokenTable {
 public:
  static absl::StatusOr<TokenTable> Load(const std::string& path);
  // The principal whose token hashes to this token's hash.
  std::optional<Principal> Find(absl::string_view token) const;
  size_t size() const { return by_hash_.size(); }

 private:
  std::map<std::string, Principal> by_hash_;
};

// Thread-safe; Reload (on SIGHUP) swaps the table only if the file parses.
class Authenticator {
 public:
  // No path: the server runs open and every caller is "anonymous" with the admin role.
  static absl::StatusOr<std::unique_ptr<Authenticator>> Create(std::optional<std::string> tokens_path);
  absl::Status Reload();
  bool open() const { return !path_.has_value(); }
  size_t tokens() const;

  // `authorization` is the metadata value ("Bearer TOKEN"), if the call carried one.
  absl::StatusOr<Principal> Authenticate(std::optional<absl::string_view> authorization) const;

 private:
  std::optional<std::string> path_;
  mutable std::mutex mu_;
  std::shared_ptr<const TokenTable> table_;
};

// The principal may see (get, list, watch, read the summary and errors of) the session.
bool CanSee(const Principal& who, const v1::SessionConfig& config);
// The principal may create sessions: PERMISSION_DENIED otherwise.
absl::Status CheckCanCreate(const Principal& who);
// The principal may feed or finalise this session it can see: its owning writer only.
absl::Status CheckCanWrite(const Principal& who, const v1::SessionConfig& config);
// The principal may delete this session it can see: its owner or an admin.
absl::Status CheckCanDelete(const Principal& who, const v1::SessionConfig& config);

}  // namespace starref

#endif  // STARREF_SERVER_ACCESS_H_
