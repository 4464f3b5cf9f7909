#include "formats/file_util.h"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <unistd.h>

#include "absl/strings/str_format.h"
#include "core/status_macros.h"

namespace starref {

absl::StatusOr<std::unique_ptr<OutputFile>> OutputFile::Open(const std::string& path) {
  auto f = std::unique_ptr<OutputFile>(new OutputFile());
  f->path_ = path;
  f->partial_ = absl::StrFormat("%s.partial-%d", path, static_cast<int>(getpid()));
  f->out_.open(f->partial_);
  if (!f->out_) {
    return absl::PermissionDeniedError(absl::StrFormat("%s: cannot write (%s)", path, std::strerror(errno)));
  }
  return f;
}

OutputFile::~OutputFile() {
  if (committed_) return;
  out_.close();
  std::remove(partial_.c_str());
}

absl::Status OutputFile::Commit() {
  out_.close();
  if (!out_) return absl::DataLossError(absl::StrFormat("%s: writing failed", path_));
  if (std::rename(partial_.c_str(), path_.c_str()) != 0) {
    return absl::PermissionDeniedError(absl::StrFormat("%s: cannot write (%s)", path_, std::strerror(errno)));
  }
  committed_ = true;
  return absl::OkStatus();
}

absl::Status CheckReadableFile(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    return absl::FailedPreconditionError(absl::StrFormat("%s: is a directory, not a file", path));
  }
  std::ifstream in(path, std::ios::binary);
  if (in) return absl::OkStatus();
  const int err = errno;
  const std::string message = absl::StrFormat("%s: cannot open: %s", path, std::strerror(err));
  if (err == ENOENT) return absl::NotFoundError(message);
  if (err == EACCES) return absl::PermissionDeniedError(message);
  return absl::UnavailableError(message);
}

absl::StatusOr<std::string> ReadFileToString(const std::string& path) {
  RETURN_IF_ERROR(CheckReadableFile(path));
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::UnavailableError(absl::StrFormat("%s: cannot open", path));
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) return absl::DataLossError(absl::StrFormat("%s: read failed", path));
  return buffer.str();
}

absl::StatusOr<EopTable> LoadEopTable(const std::string& path) {
  ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  return EopTable::Parse(text, path);
}

}  // namespace starref
