#include "uni_nav/privacy/jpeg_quality.h"

// jpeglib.h needs FILE and size_t declared first.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <csetjmp>

#include <jpeglib.h>

namespace uni_nav {
namespace privacy {

namespace {

// ITU T.81 Annex K tables K.1 (luminance) and K.2 (chrominance), natural order: what libjpeg scales by quality.
constexpr uint16_t kAnnexKLuma[64] = {16, 11, 10, 16, 24,  40,  51,  61,  12, 12, 14, 19, 26,  58,  60,  55,
                                      14, 13, 16, 24, 40,  57,  69,  56,  14, 17, 22, 29, 51,  87,  80,  62,
                                      18, 22, 37, 56, 68,  109, 103, 77,  24, 35, 55, 64, 81,  104, 113, 92,
                                      49, 64, 78, 87, 103, 121, 120, 101, 72, 92, 95, 98, 112, 100, 103, 99};
constexpr uint16_t kAnnexKChroma[64] = {17, 18, 24, 47, 99, 99, 99, 99, 18, 21, 26, 66, 99, 99, 99, 99,
                                        24, 26, 56, 99, 99, 99, 99, 99, 47, 66, 99, 99, 99, 99, 99, 99,
                                        99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99,
                                        99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99};

// libjpeg's jpeg_quality_scaling + jpeg_add_quant_table (force_baseline).
uint16_t scaled(uint16_t base, int quality) {
  const long scale = quality < 50 ? 5000L / quality : 200L - 2L * quality;
  long v = (static_cast<long>(base) * scale + 50L) / 100L;
  if (v <= 0) v = 1;
  if (v > 255) v = 255;
  return static_cast<uint16_t>(v);
}

// See src/phone/jpeg.cpp: libjpeg's error_exit longjmps back into the *Inner function that called setjmp; those hold
// only trivially destructible locals, the libjpeg structs live in the caller's frame.
struct ErrorState {
  jpeg_error_mgr mgr;  // first: libjpeg hands &mgr around as cinfo->err
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};

void onErrorExit(j_common_ptr cinfo) {
  ErrorState* e = reinterpret_cast<ErrorState*>(cinfo->err);
  (*cinfo->err->format_message)(cinfo, e->message);
  std::longjmp(e->jump, 1);
}
void onOutputMessage(j_common_ptr) {}

void initErrorState(ErrorState* e) {
  jpeg_std_error(&e->mgr);
  e->mgr.error_exit = onErrorExit;
  e->mgr.output_message = onOutputMessage;
  e->message[0] = '\0';
}

bool readInner(jpeg_decompress_struct* d, ErrorState* err, const uint8_t* data, size_t size, JpegFacts* out) {
  if (setjmp(err->jump) != 0) return false;
  jpeg_create_decompress(d);
  jpeg_mem_src(d, data, static_cast<unsigned long>(size));
  jpeg_save_markers(d, JPEG_COM, 0xFFFF);
  for (int m = 1; m < 16; ++m) jpeg_save_markers(d, JPEG_APP0 + m, 0xFFFF);
  jpeg_read_header(d, TRUE);
  out->width = static_cast<int>(d->image_width);
  out->height = static_cast<int>(d->image_height);
  out->components = d->num_components;
  out->progressive = d->progressive_mode != 0;
  for (int c = 0; c < d->num_components && c < 4; ++c) {
    out->h_samp[c] = d->comp_info[c].h_samp_factor;
    out->v_samp[c] = d->comp_info[c].v_samp_factor;
    out->quant_index[c] = d->comp_info[c].quant_tbl_no;
  }
  out->quant_tables.assign(NUM_QUANT_TBLS, std::array<uint16_t, 64>{});
  for (int t = 0; t < NUM_QUANT_TBLS; ++t) {
    if (!d->quant_tbl_ptrs[t]) continue;
    for (int k = 0; k < 64; ++k) out->quant_tables[t][k] = d->quant_tbl_ptrs[t]->quantval[k];  // natural order
  }
  for (jpeg_saved_marker_ptr m = d->marker_list; m; m = m->next) {
    JpegMarker jm;
    jm.code = m->marker;
    jm.data.assign(m->data, m->data + m->data_length);
    out->markers.push_back(std::move(jm));
  }
  return true;
}

bool isExif(const JpegMarker& m) {
  return m.code == JPEG_APP0 + 1 && m.data.size() >= 6 && std::memcmp(m.data.data(), "Exif\0\0", 6) == 0;
}

bool encodeInner(jpeg_compress_struct* c, ErrorState* err, const uint8_t* bgr, int width, int height, size_t step,
                 const JpegFacts* like, const EncodeLikeOptions* o, unsigned char** buf, unsigned long* size,
                 int* dropped) {
  if (setjmp(err->jump) != 0) return false;
  jpeg_create_compress(c);
  jpeg_mem_dest(c, buf, size);
  c->image_width = static_cast<JDIMENSION>(width);
  c->image_height = static_cast<JDIMENSION>(height);
  c->input_components = 3;
  c->in_color_space = JCS_EXT_BGR;
  jpeg_set_defaults(c);
  if (like->components == 1) jpeg_set_colorspace(c, JCS_GRAYSCALE);
  if (o->quality > 0) {
    jpeg_set_quality(c, o->quality, TRUE);
  } else {
    for (int t = 0; t < NUM_QUANT_TBLS && t < static_cast<int>(like->quant_tables.size()); ++t) {
      bool used = false;
      for (int k = 0; k < like->components; ++k) used = used || like->quant_index[k] == t;
      if (!used) continue;
      if (!c->quant_tbl_ptrs[t]) c->quant_tbl_ptrs[t] = jpeg_alloc_quant_table(reinterpret_cast<j_common_ptr>(c));
      for (int k = 0; k < 64; ++k) c->quant_tbl_ptrs[t]->quantval[k] = like->quant_tables[t][k];
      c->quant_tbl_ptrs[t]->sent_table = FALSE;
    }
  }
  for (int k = 0; k < c->num_components && k < like->components; ++k) {
    c->comp_info[k].h_samp_factor = like->h_samp[k];
    c->comp_info[k].v_samp_factor = like->v_samp[k];
    if (o->quality == 0) c->comp_info[k].quant_tbl_no = like->quant_index[k];
  }
  c->optimize_coding = o->optimize_huffman ? TRUE : FALSE;
  if (like->progressive) jpeg_simple_progression(c);
  jpeg_start_compress(c, TRUE);
  if (o->keep_markers) {
    for (const JpegMarker& m : like->markers) {
      if (isExif(m)) {
        ++*dropped;
        continue;
      }
      jpeg_write_marker(c, m.code, m.data.data(), static_cast<unsigned int>(m.data.size()));
    }
  }
  while (c->next_scanline < c->image_height) {
    JSAMPROW row = const_cast<JSAMPROW>(bgr + static_cast<size_t>(c->next_scanline) * step);
    jpeg_write_scanlines(c, &row, 1);
  }
  jpeg_finish_compress(c);
  return true;
}

}  // namespace

int estimateIjgQuality(const std::array<uint16_t, 64>& luma, const std::array<uint16_t, 64>* chroma,
                       double* mismatch) {
  int best = 1;
  double best_err = 1e300;
  for (int q = 1; q <= 100; ++q) {
    double err = 0.0;
    int n = 0;
    for (int k = 0; k < 64; ++k, ++n) err += std::abs(static_cast<int>(luma[k]) - scaled(kAnnexKLuma[k], q));
    if (chroma) {
      for (int k = 0; k < 64; ++k, ++n) err += std::abs(static_cast<int>((*chroma)[k]) - scaled(kAnnexKChroma[k], q));
    }
    err /= n;
    if (err < best_err) {
      best_err = err;
      best = q;
    }
  }
  if (mismatch) *mismatch = best_err;
  return best;
}

Status readJpegFacts(const uint8_t* data, size_t size, JpegFacts* out) {
  *out = JpegFacts{};
  if (!data || size < 4) return Status(StatusCode::kInvalidArgument, "JPEG: no data");
  jpeg_decompress_struct d;
  ErrorState err;
  initErrorState(&err);
  d.err = &err.mgr;
  const bool ok = readInner(&d, &err, data, size, out);
  jpeg_destroy_decompress(&d);
  if (!ok) return Status(StatusCode::kInvalidArgument, std::string("JPEG: ") + err.message);
  if (out->components != 1 && out->components != 3)
    return Status(StatusCode::kUnsupported, "JPEG: " + std::to_string(out->components) + " components (CMYK?)");
  const auto& luma = out->quant_tables[out->quant_index[0]];
  const std::array<uint16_t, 64>* chroma = out->components == 3 ? &out->quant_tables[out->quant_index[1]] : nullptr;
  out->estimated_quality = estimateIjgQuality(luma, chroma, &out->quality_mismatch);
  return Status::ok();
}

Status encodeLike(const uint8_t* bgr, int width, int height, size_t step, const JpegFacts& like,
                  const EncodeLikeOptions& options, std::vector<uint8_t>* out, int* dropped_exif) {
  if (width != like.width || height != like.height)
    return Status(StatusCode::kInvalidArgument, "encodeLike: image " + std::to_string(width) + "x" +
                                                    std::to_string(height) + " is not the source's " +
                                                    std::to_string(like.width) + "x" + std::to_string(like.height));
  if (options.quality < 0 || options.quality > 100)
    return Status(StatusCode::kInvalidArgument, "encodeLike: quality must be 0 (the source's) or 1..100");
  jpeg_compress_struct c;
  ErrorState err;
  initErrorState(&err);
  c.err = &err.mgr;
  unsigned char* buf = nullptr;
  unsigned long size = 0;
  int dropped = 0;
  const bool ok = encodeInner(&c, &err, bgr, width, height, step, &like, &options, &buf, &size, &dropped);
  jpeg_destroy_compress(&c);
  if (ok) out->assign(buf, buf + size);
  std::free(buf);
  if (!ok) return Status(StatusCode::kInvalidArgument, std::string("JPEG encoding: ") + err.message);
  if (dropped_exif) *dropped_exif = dropped;
  return Status::ok();
}

}  // namespace privacy
}  // namespace uni_nav
