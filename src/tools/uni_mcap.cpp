// uni_mcap: inspect, dump, validate, recover and recompress MCAP files. `uni_mcap --help`.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <iostream>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "uni_nav/cli.h"
#include "uni_nav/mcap/decode.h"
#include "uni_nav/mcap/json.h"
#include "uni_nav/mcap/reader.h"
#include "uni_nav/mcap/tools.h"
#include "uni_nav/mcap/writer.h"

using namespace uni_nav::mcap;
using json = nlohmann::ordered_json;
namespace cli = uni_nav::cli;

namespace {

using uni_nav::cli::kBadInput;
using uni_nav::cli::kFailure;
using uni_nav::cli::kOk;
// validate: 0 ok, 1 damaged, 2 unreadable.

// Each command's help (`uni_mcap CMD --help`); `uni_mcap --help` prints them all.
const char* kInfoHelp = R"(  info FILE [--json]
        duration, start/end, per-channel counts, rates, encodings and schemas, chunk compression and ratio,
        attachments, metadata; says whether the summary was read or rebuilt by scanning a damaged file, and
        which groups a partial summary lacked (rebuilt from the data section)
)";
const char* kCatHelp = R"(  cat FILE [--topics T1,T2] [--start TIME] [--end TIME] [--limit N] [--raw]
        messages in log-time order as JSON lines: topic, sequence, log_time, publish_time, schema and the decoded
        message (protobuf, json, ros1); --raw prints the bytes as base64 instead of decoding.
        TIME: seconds (12.5, 1700000000.25) or nanoseconds with an "ns" suffix; --start inclusive, --end exclusive.
        exit status 1 when messages could not be delivered (their channel has no Channel record in the file)
)";
const char* kValidateHelp = R"(  validate FILE [--quiet]
        checks every CRC, every index against the content, the statistics against the counts, and the summary
        against the data section and the spec's rules (named in the problems: e.g. chunk indexes whose messages'
        channels are not in the summary, a message without a Channel record).
        exit status: 0 ok, 1 damaged (problems listed), 2 unreadable (not MCAP, no header, cannot open)
)";
const char* kRecoverHelp = R"(  recover IN OUT [--compression zstd|lz4|none] [--chunk-size BYTES]
        rewrites a damaged or truncated file as a valid indexed file, keeping every complete record;
        reports how many messages were kept and lost
)";
const char* kCompressHelp = R"(  compress IN OUT [--compression zstd|lz4|none] [--chunk-size BYTES] [--level N]
        rewrites a file with another chunk compression and chunk size
)";
const char* kFooter = R"(
Errors name the file, the byte offset, the record and the reason. Output files are written as OUT.partial and
renamed when complete. Exit status (other commands): 0 ok, 1 failure, 2 input unreadable, 64 usage.
)";

std::string usageText() {
  return std::string(
             "uni_mcap: inspect, dump, validate, recover and recompress MCAP files\n\n"
             "usage: uni_mcap <command> [options]   (uni_mcap <command> --help: the command's options)\n\n"
             "commands:\n") +
         kInfoHelp + kCatHelp + kValidateHelp + kRecoverHelp + kCompressHelp + kFooter;
}

// The command's own parser: "uni_mcap CMD" in its messages, the command's help.
cli::Args commandArgs(const std::string& cmd, const char* help) {
  return cli::Args("uni_mcap " + cmd, std::string("usage: uni_mcap\n") + help + kFooter);
}

std::string formatTime(Timestamp t) {
  char buf[96];
  const time_t secs = static_cast<time_t>(t / 1000000000ull);
  std::snprintf(buf, sizeof(buf), "%" PRIu64 ".%09" PRIu64, static_cast<uint64_t>(t / 1000000000ull),
                static_cast<uint64_t>(t % 1000000000ull));
  std::string out = buf;
  // Timestamps after 2000 look like wall time; earlier ones are usually boot time.
  if (t / 1000000000ull > 946684800ull) {
    struct tm tm;
    gmtime_r(&secs, &tm);
    char iso[40];
    std::strftime(iso, sizeof(iso), "%Y-%m-%dT%H:%M:%SZ", &tm);
    out += std::string(" (") + iso + ")";
  }
  return out;
}

std::string humanBytes(double b) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  int u = 0;
  while (b >= 1024.0 && u < 4) {
    b /= 1024.0;
    ++u;
  }
  char buf[32];
  std::snprintf(buf, sizeof(buf), u == 0 ? "%.0f %s" : "%.2f %s", b, units[u]);
  return buf;
}

int openOrExit(const std::string& path, std::unique_ptr<FileSource>* src) {
  Status s = FileSource::open(path, src);
  if (!s) {
    std::fprintf(stderr, "uni_mcap: %s\n", s.describe().c_str());
    return kBadInput;
  }
  return kOk;
}

// Opens `path` for indexed reading (summary, or a scan of a damaged file); an exit status on failure.
int openIndexed(const std::string& path, std::unique_ptr<FileSource>* src, IndexedReader* r) {
  if (int rc = openOrExit(path, src)) return rc;
  const Status s = r->open(**src);
  if (!s) {
    std::fprintf(stderr, "uni_mcap: %s\n", s.describe(path).c_str());
    return kBadInput;
  }
  return kOk;
}

void printProblems(const std::string& file, const std::vector<Status>& problems, size_t max = 50) {
  for (size_t i = 0; i < problems.size() && i < max; ++i)
    std::fprintf(stderr, "  %s\n", problems[i].describe(file).c_str());
  if (problems.size() > max) std::fprintf(stderr, "  ... and %zu more\n", problems.size() - max);
}

// ---------------------------------------------------------------------------------------------------------------

int cmdInfo(int argc, char** argv) {
  std::string path;
  bool as_json = false;
  cli::Args args = commandArgs("info", kInfoHelp);
  args.flag("--json", &as_json).positional("FILE", &path);
  if (auto rc = args.parse(argc, argv)) return *rc;
  std::unique_ptr<FileSource> src;
  IndexedReader r;
  if (int rc = openIndexed(path, &src, &r)) return rc;
  const Summary& sum = r.summary();
  const Statistics& st = sum.statistics;
  const double duration = st.message_count ? (st.message_end_time - st.message_start_time) / 1e9 : 0.0;
  std::map<std::string, std::pair<uint64_t, uint64_t>> by_compression;  // compressed, uncompressed
  std::map<std::string, uint64_t> chunk_counts;
  for (const ChunkIndex& ci : sum.chunk_indexes) {
    const std::string c = ci.compression.empty() ? "none" : ci.compression;
    by_compression[c].first += ci.compressed_size;
    by_compression[c].second += ci.uncompressed_size;
    chunk_counts[c]++;
  }
  std::vector<Attachment> attachments;
  for (const auto& ai : sum.attachment_indexes) {
    Attachment at;
    if (r.readAttachment(ai, &at)) attachments.push_back(std::move(at));
  }
  std::vector<Metadata> metadata;
  for (const auto& mi : sum.metadata_indexes) {
    Metadata m;
    if (r.readMetadata(mi, &m)) metadata.push_back(std::move(m));
  }
  auto rate = [&](uint64_t n) { return duration > 0 && n > 1 ? (n - 1) / duration : 0.0; };

  if (as_json) {
    json j;
    j["file"] = path;
    j["size"] = src->size();
    j["profile"] = sum.header.profile;
    j["library"] = sum.header.library;
    j["summary"] = sum.has_summary_section ? "read" : "rebuilt by scanning";
    if (sum.has_summary_section) j["rebuilt_from_data"] = sum.rebuilt;
    if (!sum.scan_status.isOk()) j["damage"] = sum.scan_status.describe(path);
    j["messages"] = st.message_count;
    j["start_ns"] = st.message_start_time;
    j["end_ns"] = st.message_end_time;
    j["duration_s"] = duration;
    json chunks = json::object();
    for (const auto& kv : by_compression)
      chunks[kv.first] = {{"chunks", chunk_counts[kv.first]},
                          {"compressed_bytes", kv.second.first},
                          {"uncompressed_bytes", kv.second.second}};
    j["chunks"] = chunks;
    json chans = json::array();
    for (const auto& kv : sum.channels) {
      const Channel& c = kv.second;
      const auto sc = sum.schemas.find(c.schema_id);
      const uint64_t n = st.channel_message_counts.count(c.id) ? st.channel_message_counts.at(c.id) : 0;
      chans.push_back({{"id", c.id},
                       {"topic", c.topic},
                       {"message_encoding", c.message_encoding},
                       {"schema", sc == sum.schemas.end() ? "" : sc->second.name},
                       {"schema_encoding", sc == sum.schemas.end() ? "" : sc->second.encoding},
                       {"messages", n},
                       {"rate_hz", rate(n)},
                       {"metadata", c.metadata}});
    }
    j["channels"] = chans;
    json atts = json::array();
    for (const auto& at : attachments)
      atts.push_back({{"name", at.name}, {"media_type", at.media_type}, {"size", at.data.size()}, {"log_time", at.log_time}});
    j["attachments"] = atts;
    json meta = json::array();
    for (const auto& m : metadata) meta.push_back({{"name", m.name}, {"metadata", m.metadata}});
    j["metadata"] = meta;
    std::cout << j.dump(2) << "\n";
    return kOk;
  }

  std::printf("file:        %s (%s)\n", path.c_str(), humanBytes(static_cast<double>(src->size())).c_str());
  std::printf("profile:     %s\n", sum.header.profile.empty() ? "(none)" : sum.header.profile.c_str());
  std::printf("library:     %s\n", sum.header.library.c_str());
  std::string rebuilt;
  for (const auto& g : sum.rebuilt) rebuilt += (rebuilt.empty() ? "" : ", ") + g;
  std::printf("summary:     %s%s%s\n", sum.has_summary_section ? "read from the file" : "rebuilt by scanning the file",
              rebuilt.empty() ? "" : "; rebuilt from the data section: ", rebuilt.c_str());
  if (!sum.scan_status.isOk()) std::printf("damage:      %s\n", sum.scan_status.describe().c_str());
  std::printf("messages:    %" PRIu64 "\n", st.message_count);
  std::printf("duration:    %.3f s\n", duration);
  if (st.message_count) {
    std::printf("start:       %s\n", formatTime(st.message_start_time).c_str());
    std::printf("end:         %s\n", formatTime(st.message_end_time).c_str());
  }
  for (const auto& kv : by_compression) {
    const double ratio = kv.second.first ? static_cast<double>(kv.second.second) / kv.second.first : 0.0;
    std::printf("chunks:      %s: %" PRIu64 " chunks, %s -> %s (ratio %.2f)\n", kv.first.c_str(), chunk_counts[kv.first],
                humanBytes(static_cast<double>(kv.second.second)).c_str(),
                humanBytes(static_cast<double>(kv.second.first)).c_str(), ratio);
  }
  std::printf("channels:    %zu\n", sum.channels.size());
  for (const auto& kv : sum.channels) {
    const Channel& c = kv.second;
    const auto sc = sum.schemas.find(c.schema_id);
    const uint64_t n = st.channel_message_counts.count(c.id) ? st.channel_message_counts.at(c.id) : 0;
    std::printf("  (%u) %-32s %8" PRIu64 " msgs %8.2f Hz  %s  [%s/%s]\n", c.id, c.topic.c_str(), n, rate(n),
                sc == sum.schemas.end() ? "(no schema)" : sc->second.name.c_str(), c.message_encoding.c_str(),
                sc == sum.schemas.end() ? "-" : sc->second.encoding.c_str());
  }
  std::printf("attachments: %zu\n", attachments.size());
  for (const auto& at : attachments)
    std::printf("  %s (%s, %s)\n", at.name.c_str(), at.media_type.c_str(),
                humanBytes(static_cast<double>(at.data.size())).c_str());
  std::printf("metadata:    %zu\n", metadata.size());
  for (const auto& m : metadata) {
    std::printf("  %s:", m.name.c_str());
    for (const auto& kv : m.metadata) std::printf(" %s=%s", kv.first.c_str(), kv.second.c_str());
    std::printf("\n");
  }
  if (!sum.problems.empty()) {
    std::fprintf(stderr, "problems:\n");
    printProblems(path, sum.problems);
  }
  return kOk;
}

int cmdCat(int argc, char** argv) {
  std::string path, topics, start, end;
  int64_t limit = 0;
  bool raw = false;
  cli::Args args = commandArgs("cat", kCatHelp);
  args.option("--topics", &topics).option("--start", &start).option("--end", &end).option("--limit", &limit);
  args.flag("--raw", &raw).positional("FILE", &path);
  if (auto rc = args.parse(argc, argv)) return *rc;
  ReadMessageOptions ro;
  ro.topics = parseTopicList(topics);
  if (!start.empty() && !parseTimeArgument(start, &ro.start)) return args.usage("bad --start '" + start + "'");
  if (!end.empty() && !parseTimeArgument(end, &ro.end)) return args.usage("bad --end '" + end + "'");
  if (limit < 0) return args.usage("--limit needs a count >= 0 (0: all)");
  std::unique_ptr<FileSource> src;
  IndexedReader r;
  if (int rc = openIndexed(path, &src, &r)) return rc;
  for (const auto& t : ro.topics) {
    bool found = false;
    for (const auto& kv : r.summary().channels) found = found || kv.second.topic == t;
    if (!found) std::fprintf(stderr, "uni_mcap cat: %s: no channel with topic '%s'\n", path.c_str(), t.c_str());
  }
  std::map<uint16_t, std::unique_ptr<MessageDecoder>> decoders;
  std::set<uint16_t> undecodable;
  uint64_t n = 0;
  std::vector<Status> problems;
  std::string line;
  const Status s = r.readMessages(
      ro,
      [&](const Message& m, const Channel& c, const Schema* schema) {
        json j;
        j["topic"] = c.topic;
        j["channel_id"] = c.id;
        j["sequence"] = m.sequence;
        j["log_time"] = m.log_time;
        j["publish_time"] = m.publish_time;
        j["schema"] = schema ? schema->name : "";
        bool decoded = false;
        if (!raw && !undecodable.count(c.id)) {
          auto it = decoders.find(c.id);
          if (it == decoders.end()) {
            std::unique_ptr<MessageDecoder> d;
            Status ds = makeDecoder(schema, c, &d);
            if (!ds) {
              std::fprintf(stderr, "uni_mcap cat: %s: topic '%s' is printed as base64: %s\n", path.c_str(),
                           c.topic.c_str(), ds.describe().c_str());
              undecodable.insert(c.id);
            } else {
              it = decoders.emplace(c.id, std::move(d)).first;
            }
          }
          if (it != decoders.end()) {
            Value v;
            Status ds = it->second->decode(m.data, m.data_size, &v);
            if (ds) {
              j["message"] = toJson(v);
              decoded = true;
            } else {
              j["decode_error"] = ds.describe();
            }
          }
        }
        if (!decoded) j["data_base64"] = base64Encode(m.data, m.data_size);
        line = j.dump();
        std::fwrite(line.data(), 1, line.size(), stdout);
        std::fputc('\n', stdout);
        return limit == 0 || ++n < static_cast<uint64_t>(limit);
      },
      [&](const Status& p) { problems.push_back(p); });
  std::fflush(stdout);
  if (!r.summary().scan_status.isOk())
    std::fprintf(stderr, "uni_mcap cat: %s: damaged file read up to its last complete record: %s\n", path.c_str(),
                 r.summary().scan_status.describe().c_str());
  if (!problems.empty()) {
    std::fprintf(stderr, "uni_mcap cat: %zu problem(s):\n", problems.size());
    printProblems(path, problems);
  }
  if (!s) std::fprintf(stderr, "uni_mcap cat: %s\n", s.describe(path).c_str());
  return s ? kOk : kFailure;
}

int cmdValidate(int argc, char** argv) {
  std::string path;
  bool quiet = false;
  cli::Args args = commandArgs("validate", kValidateHelp);
  args.flag("--quiet", &quiet).positional("FILE", &path);
  if (auto rc = args.parse(argc, argv)) return *rc;
  std::unique_ptr<FileSource> src;
  if (int rc = openOrExit(path, &src)) return rc;
  const ValidationReport rep = validate(*src);
  const char* verdict = rep.verdict == ValidationReport::Verdict::kOk        ? "ok"
                        : rep.verdict == ValidationReport::Verdict::kDamaged ? "damaged"
                                                                             : "unreadable";
  if (!quiet)
    std::printf("%s: %s (%" PRIu64 " messages, %" PRIu64 " chunks, %" PRIu64 " CRCs checked, %zu problem%s)\n",
                path.c_str(), verdict, rep.messages, rep.chunks, rep.crcs_checked, rep.problems.size(),
                rep.problems.size() == 1 ? "" : "s");
  printProblems(path, rep.problems, quiet ? 10 : 200);
  switch (rep.verdict) {
    case ValidationReport::Verdict::kOk: return 0;
    case ValidationReport::Verdict::kDamaged: return 1;
    default: return 2;
  }
}

int cmdRewrite(int argc, char** argv, bool recover) {
  const std::string name = recover ? "recover" : "compress";
  WriterOptions o;
  o.library = "uni_mcap " + name;
  std::string in, out, compression;
  int64_t chunk_size = static_cast<int64_t>(o.chunk_size);
  cli::Args args = commandArgs(name, recover ? kRecoverHelp : kCompressHelp);
  args.option("--compression", &compression).option("--chunk-size", &chunk_size);
  if (!recover) args.option("--level", &o.compression_level);
  args.positional("IN", &in).positional("OUT", &out);
  if (auto rc = args.parse(argc, argv)) return *rc;
  if (in == out) return args.usage("IN and OUT must differ");
  if (!compression.empty()) {
    if (compression == "none") compression = "";
    if (!isSupportedCompression(compression)) return args.usage("--compression must be zstd, lz4 or none");
    o.compression = compression;
  }
  if (chunk_size <= 0) return args.usage("--chunk-size must be a positive number of bytes");
  o.chunk_size = static_cast<uint64_t>(chunk_size);
  const Status valid = o.validate();
  if (!valid) return args.usage(valid.message);
  std::unique_ptr<FileSource> src;
  if (int rc = openOrExit(in, &src)) return rc;
  RewriteReport rep;
  int last_pct = -1;
  Status s = rewrite(*src, out, o, &rep, [&](uint64_t done, uint64_t total) {
    const int pct = total ? static_cast<int>(100.0 * done / total) : 100;
    if (pct / 10 != last_pct / 10) {
      std::fprintf(stderr, "uni_mcap %s: %3d%%\n", name.c_str(), pct);
      last_pct = pct;
    }
  });
  if (!s) {
    std::fprintf(stderr, "uni_mcap %s: %s\n", name.c_str(), s.describe(out).c_str());
    return rep.stop.code == StatusCode::kNotMcap ? kBadInput : kFailure;
  }
  if (rep.stop.code == StatusCode::kNotMcap) {
    std::fprintf(stderr, "uni_mcap %s: %s\n", name.c_str(), rep.stop.describe(in).c_str());
    std::remove(out.c_str());
    return kBadInput;
  }
  std::printf("%s -> %s: kept %" PRIu64 " messages, %" PRIu64 " schemas, %" PRIu64 " channels, %" PRIu64
              " attachments, %" PRIu64 " metadata; lost %" PRIu64 " messages%s\n",
              in.c_str(), out.c_str(), rep.messages_kept, rep.schemas, rep.channels, rep.attachments, rep.metadata,
              rep.messages_lost, rep.lost_count_exact ? "" : " known (more may be lost in the unread tail)");
  if (!rep.stop.isOk())
    std::printf("input stopped: %s; %" PRIu64 " bytes not read\n", rep.stop.describe(in).c_str(), rep.bytes_not_read);
  if (!rep.problems.empty()) {
    std::fprintf(stderr, "%zu problem(s) in the input:\n", rep.problems.size());
    printProblems(in, rep.problems);
  }
  return kOk;
}

}  // namespace

int main(int argc, char** argv) {
  std::string cmd;
  if (auto rc = cli::command("uni_mcap", usageText(), {"info", "cat", "validate", "recover", "compress"}, argc, argv,
                             &cmd))
    return *rc;
  // The command parses the rest: argv + 1 (its argv[0] is the command's name).
  if (cmd == "info") return cmdInfo(argc - 1, argv + 1);
  if (cmd == "cat") return cmdCat(argc - 1, argv + 1);
  if (cmd == "validate") return cmdValidate(argc - 1, argv + 1);
  return cmdRewrite(argc - 1, argv + 1, cmd == "recover");
}
