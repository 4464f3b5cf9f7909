// file_util.h — whole-file reads for the command line and the server (the core does no I/O).
#ifndef STARREF_FORMATS_FILE_UTIL_H_
#define STARREF_FORMATS_FILE_UTIL_H_

#include <fstream>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/eop.h"

namespace starref {

// Whether `path` can be read as a file: NotFound, PermissionDenied or FailedPrecondition ("is a
// directory") naming the file and the system's reason.
absl::Status CheckReadableFile(const std::string& path);

// The contents of `path`; NotFound / PermissionDenied naming the file.
absl::StatusOr<std::string> ReadFileToString(const std::string& path);

// A file written aside ("PATH.partial-PID") and renamed into place by Commit(), so that a failure
// leaves no half-written PATH and an earlier PATH keeps its contents. Not committed: removed.
class OutputFile {
 public:
  static absl::StatusOr<std::unique_ptr<OutputFile>> Open(const std::string& path);
  ~OutputFile();
  std::ostream& stream() { return out_; }
  // Flushes, checks every write, and renames the file into place.
  absl::Status Commit();

 private:
  OutputFile() = default;
  std::string path_, partial_;
  std::ofstream out_;
  bool committed_ = false;
};

// Reads and parses an IERS C04 or finals2000A file.
absl::StatusOr<EopTable> LoadEopTable(const std::string& path);

}  // namespace starref

#endif  // STARREF_FORMATS_FILE_UTIL_H_
