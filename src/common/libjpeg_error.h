// Internal (not installed): libjpeg's error handling as a value, shared by the phone stream's JPEG codec
// (src/phone/jpeg.cpp) and the anonymizer's re-encoder (src/privacy/jpeg_quality.cpp). Header-only, so that neither
// library depends on the other. Include <cstdio> (jpeglib.h needs FILE and size_t) and <jpeglib.h> first.
//
// libjpeg reports errors through error_exit, which must not return: onErrorExit longjmps back to the setjmp of the
// caller's *Inner function. Such a function holds only trivially destructible locals, and everything between it and
// the longjmp is libjpeg's C code, so the jump skips no destructor. The libjpeg structs live in the frame that calls
// the *Inner function (not the one that calls setjmp), so their contents stay well defined after the jump.
#pragma once

#include <csetjmp>
#include <cstdio>

namespace uni_nav {
namespace detail {

struct LibjpegErrors {
  jpeg_error_mgr mgr;  // first: libjpeg hands &mgr around as cinfo->err
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
  bool strict = false;  ///< warnings (corrupt data libjpeg would paper over) are errors
  int max_scans = 0;    ///< decompression: refuse more scans than this (progressive bombs); 0 = no limit
};

inline LibjpegErrors* libjpegErrors(j_common_ptr cinfo) { return reinterpret_cast<LibjpegErrors*>(cinfo->err); }

inline void libjpegErrorExit(j_common_ptr cinfo) {
  LibjpegErrors* e = libjpegErrors(cinfo);
  (*cinfo->err->format_message)(cinfo, e->message);
  std::longjmp(e->jump, 1);
}

inline void libjpegEmitMessage(j_common_ptr cinfo, int msg_level) {
  if (msg_level >= 0) return;  // trace messages
  LibjpegErrors* e = libjpegErrors(cinfo);
  e->mgr.num_warnings++;
  if (e->strict) {
    (*cinfo->err->format_message)(cinfo, e->message);
    std::longjmp(e->jump, 1);
  }
}

inline void libjpegOutputMessage(j_common_ptr) {}  // never print to stderr

/// A progress monitor enforcing max_scans (set it as cinfo->progress->progress_monitor).
inline void libjpegScanLimit(j_common_ptr cinfo) {
  if (!cinfo->is_decompressor) return;
  const j_decompress_ptr d = reinterpret_cast<j_decompress_ptr>(cinfo);
  LibjpegErrors* e = libjpegErrors(cinfo);
  if (e->max_scans > 0 && d->input_scan_number > e->max_scans) {
    std::snprintf(e->message, sizeof(e->message), "more than %d scans", e->max_scans);
    std::longjmp(e->jump, 1);
  }
}

/// Sets up *e as libjpeg's error manager; then `cinfo.err = &e->mgr`.
inline void initLibjpegErrors(LibjpegErrors* e, bool strict = false, int max_scans = 0) {
  jpeg_std_error(&e->mgr);
  e->mgr.error_exit = libjpegErrorExit;
  e->mgr.emit_message = libjpegEmitMessage;
  e->mgr.output_message = libjpegOutputMessage;
  e->message[0] = '\0';
  e->strict = strict;
  e->max_scans = max_scans;
}

}  // namespace detail
}  // namespace uni_nav
