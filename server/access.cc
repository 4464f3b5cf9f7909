#include "server/access.h"

#include <openssl/crypto.h>
#include <openssl/evp.h>

#include <algorithm>
#include <fstream>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"

namespace starref {

std::string Sha256Hex(absl::string_view data) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  EVP_Digest(data.data(), data.size(), digest, &n, EVP_sha256(), nullptr);
  std::string hex;
  for (unsigned int i = 0; i < n; ++i) hex += absl::StrFormat("%02x", digest[i]);
  return hex;
}

absl::StatusOr<TokenTable> TokenTable::Load(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrFormat("--tokens %s: cannot read", path));
  TokenTable table;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    const absl::string_view text = absl::StripAsciiWhitespace(line);
    if (text.empty() || text[0] == '#') continue;
    const std::vector<absl::string_view> f = absl::StrSplit(text, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    if (f.size() != 3) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s:%d: expected PRINCIPAL ROLE SHA256HEX, found %d fields", path, number, f.size()));
    }
    Principal p{.name = std::string(f[0])};
    if (f[1] == "reader") {
      p.role = Role::kReader;
    } else if (f[1] == "writer") {
      p.role = Role::kWriter;
    } else if (f[1] == "admin") {
      p.role = Role::kAdmin;
    } else {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s:%d: role \"%s\"; must be reader, writer or admin", path, number, f[1]));
    }
    std::string hash = absl::AsciiStrToLower(f[2]);
    if (hash.size() != 64 || !std::all_of(hash.begin(), hash.end(), [](char c) { return absl::ascii_isxdigit(c); })) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s:%d: \"%s\" is not a SHA-256 in hex (64 digits)", path, number, f[2]));
    }
    if (!table.by_hash_.emplace(std::move(hash), std::move(p)).second) {
      return absl::InvalidArgumentError(absl::StrFormat("%s:%d: the same token hash twice", path, number));
    }
  }
  return table;
}

std::optional<Principal> TokenTable::Find(absl::string_view token) const {
  // The map is keyed by the hash, so the lookup reveals nothing of the token through timing
  // beyond what the hash does; the final comparison is constant-time anyway.
  const std::string hash = Sha256Hex(token);
  auto it = by_hash_.find(hash);
  if (it == by_hash_.end() || CRYPTO_memcmp(it->first.data(), hash.data(), hash.size()) != 0) return std::nullopt;
  return it->second;
}

absl::StatusOr<std::unique_ptr<Authenticator>> Authenticator::Create(std::optional<std::string> tokens_path) {
  auto a = std::unique_ptr<Authenticator>(new Authenticator());
  a->path_ = std::move(tokens_path);
  if (a->path_) {
    absl::Status s = a->Reload();
    if (!s.ok()) return s;
  }
  return a;
}

absl::Status Authenticator::Reload() {
  if (!path_) return absl::OkStatus();
  absl::StatusOr<TokenTable> table = TokenTable::Load(*path_);
  if (!table.ok()) return table.status();
  auto shared = std::make_shared<const TokenTable>(std::move(*table));
  std::lock_guard<std::mutex> lock(mu_);
  table_ = std::move(shared);
  return absl::OkStatus();
}

size_t Authenticator::tokens() const {
  std::lock_guard<std::mutex> lock(mu_);
  return table_ ? table_->size() : 0;
}

absl::StatusOr<Principal> Authenticator::Authenticate(std::optional<absl::string_view> authorization) const {
  if (open()) return Principal{.name = "anonymous", .role = Role::kAdmin};
  if (!authorization)
    return absl::UnauthenticatedError("no authorization metadata; send \"authorization: Bearer TOKEN\"");
  constexpr absl::string_view kBearer = "Bearer ";
  if (!absl::StartsWithIgnoreCase(*authorization, kBearer)) {
    return absl::UnauthenticatedError("authorization metadata is not \"Bearer TOKEN\"");
  }
  std::shared_ptr<const TokenTable> table;
  {
    std::lock_guard<std::mutex> lock(mu_);
    table = table_;
  }
  std::optional<Principal> p = table->Find(absl::StripAsciiWhitespace(authorization->substr(kBearer.size())));
  if (!p) return absl::UnauthenticatedError("the bearer token is not known to this server");
  return *p;
}

bool CanSee(const Principal& who, const v1::SessionConfig& config) {
  if (who.role == Role::kAdmin || who.name == config.owner()) return true;
  return std::find(config.readers().begin(), config.readers().end(), who.name) != config.readers().end();
}

absl::Status CheckCanCreate(const Principal& who) {
  if (who.role == Role::kWriter || who.role == Role::kAdmin) return absl::OkStatus();
  return absl::PermissionDeniedError(absl::StrFormat("principal %s is a reader: it may not create sessions", who.name));
}

absl::Status CheckCanWrite(const Principal& who, const v1::SessionConfig& config) {
  if (who.name == config.owner() && who.role != Role::kReader) return absl::OkStatus();
  return absl::PermissionDeniedError(
      absl::StrFormat("principal %s may read session of %s but not write to it", who.name, config.owner()));
}

absl::Status CheckCanDelete(const Principal& who, const v1::SessionConfig& config) {
  if (who.role == Role::kAdmin || (who.name == config.owner() && who.role != Role::kReader)) return absl::OkStatus();
  return absl::PermissionDeniedError(
      absl::StrFormat("principal %s may not delete a session of %s", who.name, config.owner()));
}

}  // namespace starref
