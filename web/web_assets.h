// web_assets.h — where the pages are, and each of their files by the name a page asks for.
#ifndef STARREF_WEB_WEB_ASSETS_H_
#define STARREF_WEB_WEB_ASSETS_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace starref {

// The folder the pages are read from: `override_dir` when not empty (--web-root); else, for a
// program run from the build tree, the source tree's web/; else the installed one,
// <prefix>/share/starref/web beside the program's <prefix>/bin.
std::string WebRoot(const std::string& override_dir);

// The IERS Earth orientation table starref ships (EOP 14 C04, 2015-2022), found like the pages:
// the source tree's tests/data/eop/ from the build tree, else <prefix>/share/starref/eop/.
std::string BundledEopTablePath();

struct WebAsset {
  std::string bytes;
  std::string content_type;
};

// A file of the pages by its name under /web/ ("session.js", "lib/dygraph.min.js"): only the
// files the pages are made of (NOT_FOUND for any other name, so no path reaches elsewhere).
absl::StatusOr<WebAsset> ReadWebAsset(const std::string& web_root, absl::string_view name);

}  // namespace starref

#endif  // STARREF_WEB_WEB_ASSETS_H_
