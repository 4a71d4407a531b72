// The page template of html_report.cc, embedded at build time from the files
// beside this header (cmake/embed_text.cmake), so they can be edited and
// checked as CSS, HTML and JavaScript.
#ifndef SDDPG_RUNTIME_HTML_HTML_REPORT_ASSETS_H_
#define SDDPG_RUNTIME_HTML_HTML_REPORT_ASSETS_H_

namespace sddpg::runtime::html_assets {

extern const char kReportCss[];   // report.css
extern const char kReportBody[];  // report_body.html: the sections the script fills
extern const char kReportJs[];    // report.js

}  // namespace sddpg::runtime::html_assets

#endif  // SDDPG_RUNTIME_HTML_HTML_REPORT_ASSETS_H_
