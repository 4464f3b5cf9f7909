#include "web/web_assets.h"

#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace starref {
namespace {

struct Known {
  absl::string_view name;  // as asked for under /web/
  absl::string_view file;  // under the web root, or the chart library's folder
  bool chart_library;
  absl::string_view content_type;
};

constexpr std::array<Known, 8> kKnown = {{
    {"index.html", "index.html", false, "text/html; charset=utf-8"},
    {"session.html", "session.html", false, "text/html; charset=utf-8"},
    {"starref.css", "starref.css", false, "text/css; charset=utf-8"},
    {"common.js", "common.js", false, "text/javascript; charset=utf-8"},
    {"sessions.js", "sessions.js", false, "text/javascript; charset=utf-8"},
    {"session.js", "session.js", false, "text/javascript; charset=utf-8"},
    {"lib/dygraph.min.js", "dygraph.min.js", true, "text/javascript; charset=utf-8"},
    {"lib/dygraph.min.css", "dygraph.min.css", true, "text/css; charset=utf-8"},
}};

std::string ExecutableDir() {
  std::array<char, 4096> path{};
  const ssize_t n = readlink("/proc/self/exe", path.data(), path.size() - 1);
  if (n <= 0) return "";
  std::string exe(path.data(), static_cast<size_t>(n));
  return exe.substr(0, exe.rfind('/'));
}

}  // namespace

std::string WebRoot(const std::string& override_dir) {
  if (!override_dir.empty()) return override_dir;
  const std::string dir = ExecutableDir();
  if (dir == STARREF_BUILD_PROGRAM_DIR) return STARREF_SOURCE_WEB_DIR;
  // Installed: beside the program's bin/, wherever the prefix (or an image) put the two.
  return absl::StrCat(dir, "/../", STARREF_INSTALLED_WEB_SUBDIR);
}

std::string BundledEopTablePath() {
  const std::string dir = ExecutableDir();
  if (dir == STARREF_BUILD_PROGRAM_DIR) return STARREF_SOURCE_EOP_TABLE;
  return absl::StrCat(dir, "/../", STARREF_INSTALLED_EOP_TABLE);
}

absl::StatusOr<WebAsset> ReadWebAsset(const std::string& web_root, absl::string_view name) {
  for (const Known& k : kKnown) {
    if (k.name != name) continue;
    const std::string path = absl::StrCat(k.chart_library ? STARREF_CHART_LIBRARY_DIR : web_root, "/", k.file);
    std::ifstream in(path, std::ios::binary);
    if (!in) {
      return absl::NotFoundError(absl::StrFormat("the page file %s cannot be read (%s); %s", path, std::strerror(errno),
                                                 k.chart_library
                                                     ? "install Debian's libjs-dygraphs (scripts/install-deps)"
                                                     : "give the folder of starref's web pages with --web-root"));
    }
    std::ostringstream bytes;
    bytes << in.rdbuf();
    return WebAsset{bytes.str(), std::string(k.content_type)};
  }
  return absl::NotFoundError(absl::StrFormat("no page file /web/%s", name));
}

}  // namespace starref
