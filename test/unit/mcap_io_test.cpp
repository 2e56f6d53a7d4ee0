// Writer -> reader round trips, recovery of damaged files and bounds on lying length fields.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>

#include <cstring>
#include <random>
#include <thread>

#include "uni_nav/mcap/compression.h"
#include "uni_nav/mcap/reader.h"
#include "uni_nav/mcap/tools.h"
#include "uni_nav/mcap/wire.h"
#include "uni_nav/mcap/writer.h"

namespace uni_nav {
namespace mcap {
namespace {

// A path in the test temp folder, unique to this process (the plain and sanitizer builds run in parallel).
std::string tempPath(const std::string& name) {
  return ::testing::TempDir() + "/" + std::to_string(::getpid()) + "_" + name;
}

struct Written {
  uint16_t channel;
  uint32_t sequence;
  Timestamp log_time;
  std::vector<uint8_t> data;
};

// Writes `n` messages on 3 channels with shuffled log times; returns the file bytes.
std::vector<uint8_t> makeFile(const WriterOptions& o, int n, std::vector<Written>* written, uint64_t seed = 1) {
  BufferSink sink;
  Writer w;
  EXPECT_TRUE(w.open(&sink, o).isOk());
  Schema schema{0, "test.Thing", "jsonschema", {'{', '}'}};
  EXPECT_TRUE(w.addSchema(&schema).isOk());
  std::vector<Channel> channels = {{0, schema.id, "/a", "json", {}}, {1, schema.id, "/b", "json", {{"k", "v"}}},
                                   {7, 0, "/c", "json", {}}};
  for (auto& c : channels) EXPECT_TRUE(w.addChannel(&c).isOk());
  std::mt19937_64 rng(seed);
  for (int i = 0; i < n; ++i) {
    Written m;
    m.channel = channels[static_cast<size_t>(i % 3)].id;
    m.sequence = static_cast<uint32_t>(i);
    m.log_time = 1000000000ull + static_cast<uint64_t>(i) * 1000 + (rng() % 5000);  // out of order, overlapping
    m.data.resize(10 + rng() % 200);
    for (auto& b : m.data) b = static_cast<uint8_t>(rng());
    Message msg{m.channel, m.sequence, m.log_time, m.log_time + 1, m.data.data(), m.data.size()};
    EXPECT_TRUE(w.write(msg).isOk());
    written->push_back(std::move(m));
  }
  Attachment a{5, 6, "calib.yaml", "text/yaml", {'a', 'b', 'c'}, 0};
  EXPECT_TRUE(w.writeAttachment(a).isOk());
  EXPECT_TRUE(w.writeMetadata(Metadata{"device", {{"model", "iPhone"}}}).isOk());
  EXPECT_TRUE(w.close().isOk());
  return sink.bytes;
}

std::vector<Written> sortedByTime(std::vector<Written> v) {
  std::stable_sort(v.begin(), v.end(), [](const Written& a, const Written& b) { return a.log_time < b.log_time; });
  return v;
}

std::vector<Written> readAll(IndexedReader& r, const ReadMessageOptions& o = {}) {
  std::vector<Written> out;
  Status s = r.readMessages(o, [&](const Message& m, const Channel&, const Schema*) {
    out.push_back(Written{m.channel_id, m.sequence, m.log_time, std::vector<uint8_t>(m.data, m.data + m.data_size)});
    return true;
  });
  EXPECT_TRUE(s.isOk()) << s.describe();
  return out;
}

void expectSame(const std::vector<Written>& a, const std::vector<Written>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].log_time, b[i].log_time) << i;
    EXPECT_EQ(a[i].channel, b[i].channel) << i;
    EXPECT_EQ(a[i].data, b[i].data) << i;
  }
}

class RoundTrip : public ::testing::TestWithParam<std::string> {};

TEST_P(RoundTrip, IndexedReaderReturnsEverythingInLogTimeOrder) {
  WriterOptions o;
  o.compression = GetParam();
  o.chunk_size = 2000;
  std::vector<Written> written;
  const auto bytes = makeFile(o, 500, &written);
  BufferSource src(bytes.data(), bytes.size());
  IndexedReader r;
  ASSERT_TRUE(r.open(src).isOk());
  const Summary& s = r.summary();
  EXPECT_TRUE(s.has_summary_section);
  EXPECT_TRUE(s.problems.empty());
  EXPECT_EQ(s.statistics.message_count, 500u);
  EXPECT_EQ(s.channels.size(), 3u);
  EXPECT_GT(s.chunk_indexes.size(), 10u);
  EXPECT_EQ(s.attachment_indexes.size(), 1u);
  EXPECT_EQ(s.metadata_indexes.size(), 1u);
  expectSame(readAll(r), sortedByTime(written));
  Attachment a;
  ASSERT_TRUE(r.readAttachment(s.attachment_indexes[0], &a).isOk());
  EXPECT_EQ(a.name, "calib.yaml");
  EXPECT_NE(a.crc, 0u);
  Metadata m;
  ASSERT_TRUE(r.readMetadata(s.metadata_indexes[0], &m).isOk());
  EXPECT_EQ(m.metadata.at("model"), "iPhone");
}

TEST_P(RoundTrip, TopicAndTimeFilters) {
  WriterOptions o;
  o.compression = GetParam();
  o.chunk_size = 3000;
  std::vector<Written> written;
  const auto bytes = makeFile(o, 400, &written);
  BufferSource src(bytes.data(), bytes.size());
  IndexedReader r;
  ASSERT_TRUE(r.open(src).isOk());
  ReadMessageOptions ro;
  ro.topics = {"/b"};
  ro.start = 1000100000ull;
  ro.end = 1000250000ull;
  std::vector<Written> expected;
  uint16_t b_id = 0;
  for (const auto& kv : r.summary().channels)
    if (kv.second.topic == "/b") b_id = kv.first;
  ASSERT_NE(b_id, 0);
  for (const auto& w : sortedByTime(written))
    if (w.channel == b_id && w.log_time >= ro.start && w.log_time < ro.end) expected.push_back(w);
  ASSERT_FALSE(expected.empty());
  expectSame(readAll(r, ro), expected);
}

TEST_P(RoundTrip, StreamReaderSeesEveryRecordAndVerifiesCrcs) {
  WriterOptions o;
  o.compression = GetParam();
  o.chunk_size = 1500;
  std::vector<Written> written;
  const auto bytes = makeFile(o, 200, &written);
  BufferSource src(bytes.data(), bytes.size());
  struct V : StreamVisitor {
    std::vector<uint32_t> seqs;
    int problems = 0;
    void onMessage(const Message& m, const RecordInfo&) override { seqs.push_back(m.sequence); }
    void onProblem(const Status&) override { ++problems; }
  } v;
  StreamOptions so;
  so.verify_data_section_crc = true;
  const StreamResult res = readStream(src, v, so);
  EXPECT_TRUE(res.status.isOk()) << res.status.describe();
  EXPECT_TRUE(res.has_footer);
  EXPECT_EQ(v.problems, 0);
  ASSERT_EQ(v.seqs.size(), 200u);
  for (uint32_t i = 0; i < 200; ++i) EXPECT_EQ(v.seqs[i], i);  // file order = write order
}

INSTANTIATE_TEST_SUITE_P(Compressions, RoundTrip, ::testing::Values("", "zstd", "lz4"));

TEST(IndexedReader, ReadAheadGivesTheSameMessagesAndStopsCleanly) {
  WriterOptions o;
  o.chunk_size = 1500;
  std::vector<Written> written;
  const auto bytes = makeFile(o, 600, &written);
  BufferSource src(bytes.data(), bytes.size());
  IndexedReader r;
  ASSERT_TRUE(r.open(src).isOk());
  ReadMessageOptions with, without;
  without.read_ahead = false;
  expectSame(readAll(r, with), readAll(r, without));
  for (int stop_after : {1, 7, 250}) {
    int n = 0;
    ASSERT_TRUE(r.readMessages(with, [&](const Message&, const Channel&, const Schema*) { return ++n < stop_after; })
                    .isOk());
    EXPECT_EQ(n, stop_after);
  }
}

TEST(IndexedReader, MemoryIsBoundedByTheChunksNotTheFile) {
  // Log times increase: chunks do not overlap, so one chunk is held, plus one read ahead per worker thread.
  BufferSink sink;
  Writer w;
  WriterOptions o;
  o.chunk_size = 64 * 1024;
  ASSERT_TRUE(w.open(&sink, o).isOk());
  Channel c{1, 0, "/big", "json", {}};
  ASSERT_TRUE(w.addChannel(&c).isOk());
  std::vector<uint8_t> payload(8000);
  std::mt19937 rng(3);
  for (auto& b : payload) b = static_cast<uint8_t>(rng());
  for (uint32_t i = 0; i < 2000; ++i) ASSERT_TRUE(w.write(Message{1, i, 1000 + i, 1000 + i, payload.data(), payload.size()}).isOk());
  ASSERT_TRUE(w.close().isOk());
  BufferSource src(sink.bytes.data(), sink.bytes.size());
  IndexedReader r;
  ASSERT_TRUE(r.open(src).isOk());
  uint64_t largest = 0, total = 0;
  for (const auto& ci : r.summary().chunk_indexes) {
    largest = std::max(largest, ci.uncompressed_size);
    total += ci.uncompressed_size;
  }
  ASSERT_GT(total, 100 * largest);
  size_t n = 0;
  ASSERT_TRUE(r.readMessages({}, [&](const Message&, const Channel&, const Schema*) { return ++n, true; }).isOk());
  EXPECT_EQ(n, 2000u);
  const uint64_t workers = std::min(4u, std::max(1u, std::thread::hardware_concurrency()));
  EXPECT_LE(r.peakChunkBytes(), (1 + (workers > 1 ? workers : 0)) * largest);
  ReadMessageOptions one_at_a_time;
  one_at_a_time.read_ahead = false;
  n = 0;
  ASSERT_TRUE(r.readMessages(one_at_a_time, [&](const Message&, const Channel&, const Schema*) { return ++n, true; }).isOk());
  EXPECT_EQ(n, 2000u);
  EXPECT_LE(r.peakChunkBytes(), largest);
  EXPECT_GT(r.peakChunkBytes(), 0u);
}

TEST(Recovery, TruncatedFilesKeepEveryCompleteChunk) {
  WriterOptions o;
  o.chunk_size = 2000;
  std::vector<Written> written;
  const auto bytes = makeFile(o, 300, &written);
  size_t previous = 0;
  for (size_t cut = 8; cut < bytes.size(); cut += 97) {
    BufferSource src(bytes.data(), cut);
    IndexedReader r;
    ASSERT_TRUE(r.open(src).isOk()) << cut;
    EXPECT_FALSE(r.summary().has_summary_section);
    EXPECT_EQ(r.summary().scan_status.code, StatusCode::kTruncated) << cut;
    const auto got = readAll(r);
    EXPECT_GE(got.size(), previous) << "a longer prefix must not keep fewer messages";
    previous = got.size();
    // Every message kept is one that was written, intact.
    for (const auto& g : got) {
      ASSERT_LT(g.sequence, written.size());
      EXPECT_EQ(g.data, written[g.sequence].data);
    }
  }
  EXPECT_GT(previous, 250u);
}

TEST(Recovery, LyingLengthsAreBoundedByTheFile) {
  WriterOptions o;
  o.chunk_size = 2000;
  std::vector<Written> written;
  auto bytes = makeFile(o, 100, &written);
  // The first chunk after the header/schema/channels: make its record length and its uncompressed size lie.
  BufferSource src0(bytes.data(), bytes.size());
  IndexedReader r0;
  ASSERT_TRUE(r0.open(src0).isOk());
  const uint64_t chunk_at = r0.summary().chunk_indexes[1].chunk_start_offset;
  auto lying = bytes;
  const uint64_t huge = ~uint64_t{0} - 5;
  std::memcpy(lying.data() + chunk_at + 1, &huge, 8);
  BufferSource src(lying.data(), lying.size());
  struct V : StreamVisitor {
  } v;
  const StreamResult res = readStream(src, v);
  EXPECT_EQ(res.status.code, StatusCode::kTruncated);
  EXPECT_EQ(res.status.offset, chunk_at);
  EXPECT_EQ(res.status.opcode, static_cast<int>(Opcode::kChunk));
  EXPECT_NE(res.status.describe("x.mcap").find("x.mcap: offset"), std::string::npos);

  auto lying2 = bytes;
  const uint64_t big = uint64_t{1} << 40;
  std::memcpy(lying2.data() + chunk_at + 9 + 16, &big, 8);  // uncompressed_size
  BufferSource src2(lying2.data(), lying2.size());
  struct P : StreamVisitor {
    std::vector<Status> problems;
    void onProblem(const Status& s) override { problems.push_back(s); }
  } p;
  const StreamResult res2 = readStream(src2, p);
  EXPECT_TRUE(res2.status.isOk());
  ASSERT_EQ(p.problems.size(), 1u);
  EXPECT_EQ(p.problems[0].offset, chunk_at);
}

TEST(Recovery, BadChunkCrcIsReportedAndTheChunkSkipped) {
  WriterOptions o;
  o.chunk_size = 2000;
  o.compression = "";
  std::vector<Written> written;
  auto bytes = makeFile(o, 100, &written);
  BufferSource src0(bytes.data(), bytes.size());
  IndexedReader r0;
  ASSERT_TRUE(r0.open(src0).isOk());
  const auto& ci = r0.summary().chunk_indexes[2];
  bytes[ci.chunk_start_offset + ci.chunk_length - 3] ^= 0xFF;  // a byte of the last message's data
  BufferSource src(bytes.data(), bytes.size());
  IndexedReader r;
  ASSERT_TRUE(r.open(src).isOk());
  std::vector<Status> problems;
  size_t n = 0;
  ASSERT_TRUE(r.readMessages({}, [&](const Message&, const Channel&, const Schema*) { return ++n, true; },
                             [&](const Status& s) { problems.push_back(s); })
                  .isOk());
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].code, StatusCode::kCrcMismatch);
  EXPECT_EQ(problems[0].offset, ci.chunk_start_offset);
  EXPECT_LT(n, 100u);
  EXPECT_GT(n, 80u);
}

TEST(Writer, UnclosedFileNeverAppearsUnderItsFinalName) {
  const std::string path = tempPath("uni_nav_unclosed.mcap");
  std::remove(path.c_str());
  std::remove((path + ".partial").c_str());
  {
    Writer w;
    ASSERT_TRUE(w.open(path, WriterOptions{}).isOk());
    Channel c{w.unusedChannelId(), 0, "/x", "json", {}};
    ASSERT_TRUE(w.addChannel(&c).isOk());
    Channel dup{c.id, 0, "/y", "json", {}};
    EXPECT_FALSE(w.addChannel(&dup).isOk());
    uint8_t d[3] = {1, 2, 3};
    ASSERT_TRUE(w.write(Message{c.id, 0, 1, 1, d, 3}).isOk());
  }  // destroyed without close()
  FILE* f = std::fopen(path.c_str(), "rb");
  EXPECT_EQ(f, nullptr);
  if (f) std::fclose(f);
  f = std::fopen((path + ".partial").c_str(), "rb");
  EXPECT_NE(f, nullptr);
  if (f) std::fclose(f);
  std::remove((path + ".partial").c_str());
}

bool exists(const std::string& path) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (f) std::fclose(f);
  return f != nullptr;
}

TEST(WriteFile, WholeFileUnderItsNameOnlyWhenComplete) {
  const std::string path = tempPath("uni_nav_write_file.txt");
  ASSERT_TRUE(writeFile(path, std::string("one\0two", 7)).isOk());
  EXPECT_FALSE(exists(path + ".partial"));
  FILE* f = std::fopen(path.c_str(), "rb");
  ASSERT_NE(f, nullptr);
  char buf[16];
  const size_t n = std::fread(buf, 1, sizeof(buf), f);
  std::fclose(f);
  EXPECT_EQ(std::string(buf, n), std::string("one\0two", 7));
  std::remove(path.c_str());
  // A folder that does not exist: kIoError naming the file, nothing left behind.
  const std::string bad = tempPath("no_such_folder") + "/x.txt";
  const Status s = writeFile(bad, "x");
  EXPECT_EQ(s.code, StatusCode::kIoError);
  EXPECT_NE(s.message.find("x.txt"), std::string::npos) << s.message;
  EXPECT_FALSE(exists(bad + ".partial"));
  // A name that cannot be renamed to (a folder there): the .partial is removed.
  const std::string dir = tempPath("uni_nav_write_file_dir");
  ASSERT_EQ(::mkdir(dir.c_str(), 0755) == 0 || errno == EEXIST, true);
  EXPECT_FALSE(writeFile(dir, "x").isOk());
  EXPECT_FALSE(exists(dir + ".partial"));
  ::rmdir(dir.c_str());
}

TEST(ToolArguments, TimesAndTopicLists) {
  Timestamp t = 0;
  EXPECT_TRUE(parseTimeArgument("1.5", &t));
  EXPECT_EQ(t, 1500000000u);
  EXPECT_TRUE(parseTimeArgument("1700000000.25", &t));
  EXPECT_NEAR(static_cast<double>(t), 1700000000250000000.0, 512.0);  // seconds as a double: 256 ns steps here
  EXPECT_TRUE(parseTimeArgument("42ns", &t));
  EXPECT_EQ(t, 42u);
  for (const char* bad : {"", "ns", "-1", "x", "1.5s", "12xns", "inf", "nan"})
    EXPECT_FALSE(parseTimeArgument(bad, &t)) << bad;
  EXPECT_EQ(parseTopicList("/a,/b,,/a,"), (std::set<std::string>{"/a", "/b"}));
  EXPECT_TRUE(parseTopicList("").empty());
}

TEST(Writer, UnchunkedFilesReadBack) {
  WriterOptions o;
  o.chunked = false;
  std::vector<Written> written;
  const auto bytes = makeFile(o, 50, &written);
  BufferSource src(bytes.data(), bytes.size());
  IndexedReader r;
  ASSERT_TRUE(r.open(src).isOk());
  EXPECT_TRUE(r.summary().chunk_indexes.empty());
  EXPECT_EQ(r.summary().unchunked_messages.size(), 50u);
  expectSame(readAll(r), sortedByTime(written));
}

TEST(Reader, NotMcapAndStubs) {
  const uint8_t junk[] = {'h', 'e', 'l', 'l', 'o', ' ', 'w', 'o', 'r', 'l', 'd'};
  BufferSource s1(junk, sizeof(junk));
  IndexedReader r;
  EXPECT_EQ(r.open(s1).code, StatusCode::kNotMcap);
  BufferSource s2(kMagic, 5);
  EXPECT_EQ(r.open(s2).code, StatusCode::kTruncated);
  BufferSource s3(kMagic, 8);
  EXPECT_TRUE(r.open(s3).isOk());
  EXPECT_EQ(r.summary().scan_status.code, StatusCode::kTruncated);
}

TEST(Compression, Crc32MatchesZlibCheckValue) {
  const char* s = "123456789";
  EXPECT_EQ(crc32(0, reinterpret_cast<const uint8_t*>(s), 9), 0xCBF43926u);
}

TEST(Compression, Crc32MatchesZlibOnEveryLengthAndChaining) {
  // The carry-less-multiplication path (>= 256 bytes) against a plain bitwise CRC-32.
  auto reference = [](uint32_t crc, const uint8_t* p, size_t n) {
    crc = ~crc;
    for (size_t i = 0; i < n; ++i) {
      crc ^= p[i];
      for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    }
    return ~crc;
  };
  std::mt19937 rng(11);
  std::vector<uint8_t> buf(5000);
  for (auto& b : buf) b = static_cast<uint8_t>(rng());
  for (size_t n = 0; n < 1200; n += (n < 300 ? 1 : 7)) {
    const size_t off = rng() % 16;  // unaligned starts
    ASSERT_EQ(crc32(0, buf.data() + off, n), reference(0, buf.data() + off, n)) << n;
    const uint32_t seed = static_cast<uint32_t>(rng());
    ASSERT_EQ(crc32(seed, buf.data() + off, n), reference(seed, buf.data() + off, n)) << n;
  }
  const uint32_t whole = crc32(0, buf.data(), buf.size());
  EXPECT_EQ(crc32(crc32(0, buf.data(), 1777), buf.data() + 1777, buf.size() - 1777), whole);
  EXPECT_EQ(whole, reference(0, buf.data(), buf.size()));
}

}  // namespace
}  // namespace mcap
}  // namespace uni_nav
