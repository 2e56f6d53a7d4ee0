// Byte sources and sinks of the MCAP library.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "uni_nav/mcap/status.h"

namespace uni_nav {
namespace mcap {

/// Random-access bytes. `data()` stays valid for the life of the source.
class Source {
 public:
  virtual ~Source() = default;
  virtual const uint8_t* data() const = 0;
  virtual uint64_t size() const = 0;
  virtual const std::string& name() const = 0;
  /// A hint: bytes [offset, offset + size) will not be read again soon. Data stays valid (a mapped file re-reads
  /// what is touched again); readers call it after each chunk so that memory stays bounded on long files.
  virtual void release(uint64_t offset, uint64_t size) const {
    (void)offset;
    (void)size;
  }
};

/// A file mapped read-only (the page cache holds it, not the heap).
class FileSource : public Source {
 public:
  static Status open(const std::string& path, std::unique_ptr<FileSource>* out);
  ~FileSource() override;
  const uint8_t* data() const override { return data_; }
  uint64_t size() const override { return size_; }
  const std::string& name() const override { return path_; }
  /// Drops the whole pages of the range from this process's mapping (MADV_DONTNEED; the page cache keeps them).
  void release(uint64_t offset, uint64_t size) const override;

 private:
  FileSource() = default;
  std::string path_;
  const uint8_t* data_ = nullptr;
  uint64_t size_ = 0;
  void* map_ = nullptr;
};

/// Bytes in memory (tests, fuzzing).
class BufferSource : public Source {
 public:
  BufferSource(const uint8_t* data, uint64_t size, std::string name = "<buffer>")
      : data_(data), size_(size), name_(std::move(name)) {}
  const uint8_t* data() const override { return data_; }
  uint64_t size() const override { return size_; }
  const std::string& name() const override { return name_; }

 private:
  const uint8_t* data_;
  uint64_t size_;
  std::string name_;
};

/// Sequential output.
class Sink {
 public:
  virtual ~Sink() = default;
  virtual Status write(const uint8_t* data, size_t size) = 0;
  virtual uint64_t position() const = 0;
  /// Makes the output final (a file: flush, fsync, rename the temporary name to the final one).
  virtual Status finish() = 0;
};

/// Writes to `<path>.partial` and renames it to `path` only in finish(): an interrupted write never leaves a file
/// under the final name. A destroyed, unfinished sink leaves the .partial file (it can be recovered).
class FileSink : public Sink {
 public:
  static Status open(const std::string& path, std::unique_ptr<FileSink>* out);
  ~FileSink() override;
  Status write(const uint8_t* data, size_t size) override;
  uint64_t position() const override { return position_; }
  Status finish() override;
  const std::string& partialPath() const { return partial_; }

 private:
  FileSink() = default;
  Status flush();
  std::string path_, partial_;
  int fd_ = -1;
  uint64_t position_ = 0;
  std::vector<uint8_t> buffer_;
};

/// A whole file at once through a FileSink: `path`.partial, renamed to `path` when complete; on a failure the
/// .partial is removed and the Status names the file (kIoError).
Status writeFile(const std::string& path, const std::string& bytes);

class BufferSink : public Sink {
 public:
  Status write(const uint8_t* data, size_t size) override {
    bytes.insert(bytes.end(), data, data + size);
    return Status::ok();
  }
  uint64_t position() const override { return bytes.size(); }
  Status finish() override { return Status::ok(); }
  std::vector<uint8_t> bytes;
};

}  // namespace mcap
}  // namespace uni_nav
