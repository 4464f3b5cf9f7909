#include "web/report_page.h"

#include <cstring>

#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_replace.h"
#include "core/status_macros.h"
#include "web/web_assets.h"

namespace starref {
namespace {

// Where session.html names its data; the report puts the data there.
constexpr char kDataMarker[] = "<!-- starref-report-data -->";
// A file opened from disk has no server to set a policy: its own keeps it from the network.
constexpr char kFilePolicy[] =
    R"(<meta http-equiv="Content-Security-Policy" content="default-src 'none'; script-src 'unsafe-inline'; )"
    R"(style-src 'unsafe-inline'; img-src data:; base-uri 'none'; form-action 'none'">)";

// Text inside <script> or <style> ends at the first "</script" or "</style" (in any case), and
// "<!--" inside a script changes how the HTML parser reads what follows: each is written with a
// backslash, which JavaScript's strings and regular expressions read as the same characters.
std::string InlineSafe(absl::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (size_t i = 0; i < text.size(); ++i) {
    const absl::string_view rest = text.substr(i);
    if (rest.size() >= 2 && rest[0] == '<' && rest[1] == '/' &&
        (absl::StartsWithIgnoreCase(rest.substr(2), "script") || absl::StartsWithIgnoreCase(rest.substr(2), "style"))) {
      out += "<\\/";
      ++i;  // the '/'
      continue;
    }
    if (absl::StartsWith(rest, "<!--")) {
      out += "<\\!--";
      i += 3;
      continue;
    }
    out.push_back(text[i]);
  }
  return out;
}

// A source-map comment names a file the report does not hold (and a browser would ask for it).
std::string WithoutSourceMap(std::string text) {
  for (const auto& [open, close] : {std::pair<std::string, std::string>{"//# sourceMappingURL=", "\n"},
                                    std::pair<std::string, std::string>{"/*# sourceMappingURL=", "*/"}}) {
    for (size_t at = text.find(open); at != std::string::npos; at = text.find(open, at)) {
      const size_t end = text.find(close, at);
      text.erase(at, end == std::string::npos ? std::string::npos : end + close.size() - at);
    }
  }
  return text;
}

// JSON inside <script>: every "</" and "<!" written with JSON's escapes, which read back the same.
std::string JsonInlineSafe(absl::string_view json) {
  return absl::StrReplaceAll(json, {{"</", "<\\/"}, {"<!", "\\u003c!"}});
}

}  // namespace

absl::StatusOr<std::string> SelfContainedReport(const std::string& web_root, absl::string_view data_json) {
  ASSIGN_OR_RETURN(const WebAsset page, ReadWebAsset(web_root, "session.html"));
  std::string html = page.bytes;
  // Each asset the page links becomes inline; the page links only files ReadWebAsset knows.
  for (absl::string_view name : {"lib/dygraph.min.css", "starref.css"}) {
    const std::string link = absl::StrCat(R"(<link rel="stylesheet" href="/web/)", name, R"(">)");
    if (html.find(link) == std::string::npos) continue;
    ASSIGN_OR_RETURN(const WebAsset css, ReadWebAsset(web_root, name));
    absl::StrReplaceAll({{link, absl::StrCat("<style>\n", InlineSafe(WithoutSourceMap(css.bytes)), "\n</style>")}},
                        &html);
  }
  for (absl::string_view name : {"lib/dygraph.min.js", "common.js", "session.js"}) {
    const std::string tag = absl::StrCat(R"(<script src="/web/)", name, R"("></script>)");
    if (html.find(tag) == std::string::npos) {
      return absl::InternalError(absl::StrFormat("%s/session.html does not load /web/%s", web_root, name));
    }
    ASSIGN_OR_RETURN(const WebAsset js, ReadWebAsset(web_root, name));
    absl::StrReplaceAll({{tag, absl::StrCat("<script>\n", InlineSafe(WithoutSourceMap(js.bytes)), "\n</script>")}},
                        &html);
  }
  const size_t marker = html.find(kDataMarker);
  if (marker == std::string::npos) {
    return absl::InternalError(absl::StrFormat("%s/session.html has no %s", web_root, kDataMarker));
  }
  html.replace(marker, std::strlen(kDataMarker),
               absl::StrCat(R"(<script type="application/json" id="starref-report-data">)", JsonInlineSafe(data_json),
                            "</script>"));
  const size_t head = html.find("<head>");
  if (head == std::string::npos) return absl::InternalError(absl::StrFormat("%s/session.html has no <head>", web_root));
  html.insert(head + std::strlen("<head>"), absl::StrCat("\n", kFilePolicy));
  return html;
}

}  // namespace starref
