// The MCAP layout matrix (test/mcap/js/gen_matrix.mjs): every combination of the optional layout features over small
// record sets, and files whose summary breaks the spec or disagrees with the data section. For each file, the
// streaming reader, the indexed reader and validate() must agree with what the generator wrote (<name>.json).
//   UNI_NAV_MCAP_MATRIX: folder with the files and matrix.json
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "uni_nav/mcap/reader.h"
#include "uni_nav/mcap/tools.h"
#include "mcap_test_util.h"

namespace uni_nav {
namespace mcap {
namespace {

using json = nlohmann::json;

std::string matrixDir() {
  const char* v = std::getenv("UNI_NAV_MCAP_MATRIX");
  return v ? v : "";
}

json load(const std::string& path) {
  std::ifstream f(path);
  if (!f) return json();
  return json::parse(f);
}

using test::hex;
using test::u64;
std::string hex(const ByteArray& b) { return hex(b.data(), b.size()); }


// One message as a comparable line.
std::string line(uint16_t channel, uint32_t sequence, uint64_t log_time, uint64_t publish_time,
                 const std::string& data_hex) {
  std::ostringstream o;
  o << channel << "/" << sequence << "@" << log_time << "/" << publish_time << ":" << data_hex;
  return o.str();
}
std::string line(const json& m) {
  return line(m["channel_id"].get<uint16_t>(), m["sequence"].get<uint32_t>(), u64(m["log_time"]),
              u64(m["publish_time"]), m["data_hex"].get<std::string>());
}
std::string line(const Message& m) {
  return line(m.channel_id, m.sequence, m.log_time, m.publish_time, hex(m.data, m.data_size));
}

std::string join(const std::vector<std::string>& v) {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : " | ") + s;
  return out;
}

// What a file holds, as the expectation says and as a reader found it.
struct Content {
  std::vector<std::string> schemas, channels, messages, attachments, metadata;
};

std::string schemaLine(uint16_t id, const std::string& name, const std::string& enc, const std::string& data) {
  return std::to_string(id) + " " + name + " " + enc + " " + data;
}
std::string channelLine(uint16_t id, uint16_t schema, const std::string& topic, const std::string& enc,
                        const json& metadata) {
  return std::to_string(id) + " " + std::to_string(schema) + " " + topic + " " + enc + " " + metadata.dump();
}
std::string attachmentLine(const std::string& name, const std::string& media, uint64_t log, uint64_t create,
                           const std::string& data) {
  return name + " " + media + " " + std::to_string(log) + " " + std::to_string(create) + " " + data;
}

std::string str(const json& j) { return j.get<std::string>(); }
std::string schemaLine(const json& s) {
  return schemaLine(s["id"].get<uint16_t>(), str(s["name"]), str(s["encoding"]), str(s["data_hex"]));
}
std::string channelLine(const json& x) {
  return channelLine(x["id"].get<uint16_t>(), x["schema_id"].get<uint16_t>(), str(x["topic"]),
                     str(x["message_encoding"]), x["metadata"]);
}

Content expected(const json& e) {
  Content c;
  for (const auto& s : e["schemas"]) c.schemas.push_back(schemaLine(s));
  for (const auto& x : e["channels"]) c.channels.push_back(channelLine(x));
  for (const auto& m : e["messages"]) c.messages.push_back(line(m));
  for (const auto& a : e["attachments"])
    c.attachments.push_back(attachmentLine(str(a["name"]), str(a["media_type"]), u64(a["log_time"]),
                                           u64(a["create_time"]), str(a["data_hex"])));
  for (const auto& m : e["metadata"]) c.metadata.push_back(str(m["name"]) + " " + m["metadata"].dump());
  return c;
}

json mapJson(const KeyValueMap& m) {
  json j = json::object();
  for (const auto& kv : m) j[kv.first] = kv.second;
  return j;
}

// Every record of the data section, in file order, through readStream().
class Collect : public StreamVisitor {
 public:
  void onSchema(const Schema& s, const RecordInfo& r) override {
    if (!r.in_summary) c.schemas.push_back(schemaLine(s.id, s.name, s.encoding, hex(s.data)));
  }
  void onChannel(const Channel& x, const RecordInfo& r) override {
    if (!r.in_summary)
      c.channels.push_back(channelLine(x.id, x.schema_id, x.topic, x.message_encoding, mapJson(x.metadata)));
  }
  void onMessage(const Message& m, const RecordInfo&) override { c.messages.push_back(line(m)); }
  void onAttachment(const Attachment& a, const RecordInfo&) override {
    c.attachments.push_back(attachmentLine(a.name, a.media_type, a.log_time, a.create_time, hex(a.data)));
  }
  void onMetadata(const Metadata& m, const RecordInfo&) override {
    c.metadata.push_back(m.name + " " + mapJson(m.metadata).dump());
  }
  void onProblem(const Status& s) override { problems.push_back(s.describe()); }
  Content c;
  std::vector<std::string> problems;
};

// Checks one file; returns what disagrees.
std::vector<std::string> checkFile(const std::string& dir, const std::string& name) {
  std::vector<std::string> bad;
  auto want = [&](bool ok, const std::string& what) {
    if (!ok) bad.push_back(what);
    return ok;
  };
  const json e = load(dir + "/" + name + ".json");
  if (!want(!e.is_null(), "no expectation")) return bad;
  std::unique_ptr<FileSource> src;
  if (!want(FileSource::open(dir + "/" + e["file"].get<std::string>(), &src).isOk(), "cannot open")) return bad;
  const Content exp = expected(e);

  // Streaming reader: every record, in file order.
  Collect v;
  const StreamResult sr = readStream(*src, v);
  want(sr.status.isOk() && sr.has_footer, "readStream: " + sr.status.describe());
  want(v.problems.empty(), "readStream problems: " + join(v.problems));
  want(v.c.schemas == exp.schemas, "readStream schemas: " + join(v.c.schemas));
  want(v.c.channels == exp.channels, "readStream channels: " + join(v.c.channels));
  want(v.c.messages == exp.messages, "readStream messages: " + std::to_string(v.c.messages.size()));
  want(v.c.attachments == exp.attachments, "readStream attachments: " + join(v.c.attachments));
  want(v.c.metadata == exp.metadata, "readStream metadata: " + join(v.c.metadata));

  // Indexed reader: the summary, completed, and every deliverable message in log-time order.
  IndexedReader r;
  if (!want(r.open(*src).isOk(), "open")) return bad;
  const Summary& sum = r.summary();
  std::map<uint16_t, std::string> exp_schemas, exp_channels, got_schemas, got_channels;
  for (const auto& s : e["schemas"]) exp_schemas.emplace(s["id"].get<uint16_t>(), schemaLine(s));
  for (const auto& x : e["channels"]) exp_channels.emplace(x["id"].get<uint16_t>(), channelLine(x));
  for (const auto& kv : sum.schemas)
    got_schemas[kv.first] = schemaLine(kv.first, kv.second.name, kv.second.encoding, hex(kv.second.data));
  for (const auto& kv : sum.channels)
    got_channels[kv.first] = channelLine(kv.first, kv.second.schema_id, kv.second.topic, kv.second.message_encoding,
                                         mapJson(kv.second.metadata));
  want(got_schemas == exp_schemas, "summary schemas: " + std::to_string(got_schemas.size()));
  want(got_channels == exp_channels, "summary channels: " + std::to_string(got_channels.size()));
  const json& st = e["statistics"];
  if (want(sum.has_statistics, "no statistics") && !e["statistics_wrong"].get<bool>()) {
    const Statistics& s = sum.statistics;
    want(s.message_count == u64(st["message_count"]), "statistics message_count " + std::to_string(s.message_count));
    if (s.message_count > 0)
      want(s.message_start_time == u64(st["message_start_time"]) && s.message_end_time == u64(st["message_end_time"]),
           "statistics times");
    std::map<std::string, std::string> counts;
    for (const auto& kv : s.channel_message_counts) counts[std::to_string(kv.first)] = std::to_string(kv.second);
    want(counts == st["channel_message_counts"].get<std::map<std::string, std::string>>(),
         "statistics channel_message_counts");
    want(s.schema_count == st["schema_count"].get<uint64_t>() && s.channel_count == st["channel_count"].get<uint64_t>(),
         "statistics schema/channel counts");
    want(s.attachment_count == st["attachment_count"].get<uint64_t>() &&
             s.metadata_count == st["metadata_count"].get<uint64_t>(),
         "statistics attachment/metadata counts");
  }
  want(sum.chunk_indexes.size() == e["chunk_count"].get<size_t>(),
       "chunk indexes " + std::to_string(sum.chunk_indexes.size()));
  std::vector<std::string> atts, metas;
  for (const AttachmentIndex& ai : sum.attachment_indexes) {
    Attachment a;
    if (want(r.readAttachment(ai, &a).isOk(), "readAttachment " + ai.name))
      atts.push_back(attachmentLine(a.name, a.media_type, a.log_time, a.create_time, hex(a.data)));
  }
  for (const MetadataIndex& mi : sum.metadata_indexes) {
    Metadata m;
    if (want(r.readMetadata(mi, &m).isOk(), "readMetadata " + mi.name))
      metas.push_back(m.name + " " + mapJson(m.metadata).dump());
  }
  want(atts == exp.attachments, "attachments: " + join(atts));
  want(metas == exp.metadata, "metadata: " + join(metas));

  // Deliverable messages, log-time order (ties: file order).
  std::vector<std::pair<uint64_t, std::string>> order;
  std::map<std::string, std::string> topic_of;  // line -> topic
  for (const auto& i : e["deliverable"]) {
    const json& m = e["messages"][i.get<size_t>()];
    order.emplace_back(u64(m["log_time"]), line(m));
    for (const auto& c : e["channels"])
      if (c["id"] == m["channel_id"]) topic_of[line(m)] = str(c["topic"]);
  }
  std::stable_sort(order.begin(), order.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<std::string> exp_read;
  for (const auto& o : order) exp_read.push_back(o.second);
  const bool lost = e["deliverable"].size() != e["messages"].size();
  // `complete`: the read covers every message, so lost ones must be reported.
  auto read = [&](const ReadMessageOptions& o, const std::string& what, const std::vector<std::string>& expect,
                  bool complete) {
    std::vector<std::string> got;
    std::vector<std::string> problems;
    const Status s = r.readMessages(
        o,
        [&](const Message& m, const Channel& c, const Schema* schema) {
          got.push_back(line(m));
          want(c.id == m.channel_id && (c.schema_id == 0 || schema == nullptr || schema->id == c.schema_id),
               what + ": channel/schema of a message");
          return true;
        },
        [&](const Status& p) { problems.push_back(p.describe()); });
    want(got == expect, what + ": " + std::to_string(got.size()) + " messages, expected " +
                            std::to_string(expect.size()));
    if (lost && complete)
      want(s.code == StatusCode::kMissingRecord && !problems.empty(), what + ": lost messages not reported");
    else if (!lost)
      want(s.isOk(), what + ": " + s.describe());
  };
  ReadMessageOptions all;
  read(all, "readMessages", exp_read, true);
  ReadMessageOptions one_thread;
  one_thread.read_ahead = false;
  read(one_thread, "readMessages one thread", exp_read, true);
  if (!exp_read.empty()) {
    ReadMessageOptions by_topic;
    by_topic.topics = {topic_of[exp_read.front()]};
    std::vector<std::string> sel;
    for (const auto& l : exp_read)
      if (topic_of[l] == topic_of[exp_read.front()]) sel.push_back(l);
    read(by_topic, "readMessages --topics", sel, false);
    // A time window: [second message, last message).
    ReadMessageOptions window;
    window.start = order[std::min<size_t>(1, order.size() - 1)].first;
    window.end = order.back().first;
    std::vector<std::string> in;
    for (const auto& o : order)
      if (o.first >= window.start && o.first < window.end) in.push_back(o.second);
    read(window, "readMessages window", in, false);
  }
  // A fresh reader that reads messages before asking for the summary (the lazy path).
  {
    IndexedReader fresh;
    (void)fresh.open(*src);
    std::vector<std::string> got;
    (void)fresh.readMessages(all, [&](const Message& m, const Channel&, const Schema*) {
      got.push_back(line(m));
      return true;
    });
    want(got == exp_read, "fresh readMessages: " + std::to_string(got.size()) + " messages");
  }

  // validate(): ok, or damaged naming each broken rule and each disagreement.
  const ValidationReport rep = validate(*src);
  std::string problems;
  for (const Status& p : rep.problems) problems += p.describe() + "\n";
  if (e["violations"].empty() && e["index_damage"].empty()) {
    want(rep.verdict == ValidationReport::Verdict::kOk, "validate: " + problems);
  } else {
    want(rep.verdict == ValidationReport::Verdict::kDamaged, "validate not damaged");
    for (const auto& rule : e["violations"])
      want(problems.find("'" + rule.get<std::string>() + "'") != std::string::npos,
           "validate does not name " + rule.get<std::string>() + ": " + problems);
    for (const auto& word : e["index_damage"])
      want(problems.find(word.get<std::string>()) != std::string::npos,
           "validate does not report " + word.get<std::string>() + ": " + problems);
  }
  // Rules are named only when broken.
  for (const Status& p : rep.problems)
    if (p.code == StatusCode::kSpecViolation) {
      bool listed = false;
      for (const auto& rule : e["violations"])
        listed = listed || p.message.find("'" + rule.get<std::string>() + "'") != std::string::npos;
      want(listed, "validate names a rule the file does not break: " + p.describe());
    }
  return bad;
}

TEST(McapMatrix, EveryLayoutReadCompletely) {
  const std::string dir = matrixDir();
  const json index = load(dir + "/matrix.json");
  ASSERT_FALSE(index.is_null()) << "UNI_NAV_MCAP_MATRIX (" << dir << ") has no matrix.json; run gen_matrix.mjs";
  size_t matrix = 0, matrix_ok = 0, broken = 0, broken_ok = 0;
  for (const auto& f : index["files"]) {
    const std::string name = str(f["name"]);
    const std::vector<std::string> bad = checkFile(dir, name);
    const bool in_matrix = f["matrix"].get<bool>();
    (in_matrix ? matrix : broken)++;
    if (bad.empty()) (in_matrix ? matrix_ok : broken_ok)++;
    else ADD_FAILURE() << name << ": " << join(bad).substr(0, 1500);
  }
  std::printf("matrix: %zu of %zu files pass; broken summaries: %zu of %zu\n", matrix_ok, matrix, broken_ok, broken);
  EXPECT_EQ(matrix, index["matrix_files"].get<size_t>());
  EXPECT_GE(matrix, 400u);
  EXPECT_GE(broken, 11u);
}

}  // namespace
}  // namespace mcap
}  // namespace uni_nav
