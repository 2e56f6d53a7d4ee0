// libFuzzer target: the MCAP streaming reader, the indexed reader (summary, message merge), validation and the
// message decoders must never crash, hang or allocate without bound on any input.
// Build: scripts/fuzz_mcap.sh (clang, -fsanitize=fuzzer,address,undefined).
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>

#include "uni_nav/mcap/decode.h"
#include "uni_nav/mcap/reader.h"
#include "uni_nav/mcap/tools.h"

using namespace uni_nav::mcap;

namespace {

class Visitor : public StreamVisitor {
 public:
  void onSchema(const Schema& s, const RecordInfo&) override { schemas[s.id] = s; }
  void onChannel(const Channel& c, const RecordInfo&) override {
    const auto it = schemas.find(c.schema_id);
    std::unique_ptr<MessageDecoder> d;
    if (makeDecoder(it == schemas.end() ? nullptr : &it->second, c, &d)) decoders[c.id] = std::move(d);
  }
  void onMessage(const Message& m, const RecordInfo&) override {
    const auto it = decoders.find(m.channel_id);
    if (it == decoders.end()) return;
    Value v;
    (void)it->second->decode(m.data, m.data_size, &v);
  }
  std::map<uint16_t, Schema> schemas;
  std::map<uint16_t, std::unique_ptr<MessageDecoder>> decoders;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  BufferSource src(data, size, "fuzz");
  StreamOptions o;
  o.max_chunk_uncompressed_size = 64u << 20;  // within libFuzzer's default RSS limit
  o.verify_data_section_crc = true;
  Visitor v;
  (void)readStream(src, v, o);

  IndexedReader r;
  if (r.open(src, o)) {
    uint64_t n = 0;
    (void)r.readMessages({}, [&](const Message&, const Channel&, const Schema*) { return ++n < 100000; });
    for (const auto& ai : r.summary().attachment_indexes) {
      Attachment a;
      if (ai.data_size < (64u << 20)) (void)r.readAttachment(ai, &a);
    }
    for (const auto& mi : r.summary().metadata_indexes) {
      Metadata m;
      (void)r.readMetadata(mi, &m);
    }
  }
  (void)validate(src);
  return 0;
}
