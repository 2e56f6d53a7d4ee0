#include "uni_nav/mcap/io.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace uni_nav {
namespace mcap {

namespace {
std::string errnoText() { return std::strerror(errno); }
}  // namespace

Status FileSource::open(const std::string& path, std::unique_ptr<FileSource>* out) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return Status(StatusCode::kIoError, path + ": cannot open: " + errnoText());
  struct stat st;
  if (::fstat(fd, &st) != 0) {
    const std::string why = errnoText();
    ::close(fd);
    return Status(StatusCode::kIoError, path + ": cannot stat: " + why);
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    return Status(StatusCode::kIoError, path + ": not a regular file");
  }
  std::unique_ptr<FileSource> src(new FileSource());
  src->path_ = path;
  src->size_ = static_cast<uint64_t>(st.st_size);
  if (src->size_ > 0) {
    void* map = ::mmap(nullptr, src->size_, PROT_READ, MAP_PRIVATE, fd, 0);
    if (map == MAP_FAILED) {
      const std::string why = errnoText();
      ::close(fd);
      return Status(StatusCode::kIoError, path + ": cannot map: " + why);
    }
    ::madvise(map, src->size_, MADV_SEQUENTIAL);
    src->map_ = map;
    src->data_ = static_cast<const uint8_t*>(map);
  }
  ::close(fd);
  *out = std::move(src);
  return Status::ok();
}

void FileSource::release(uint64_t offset, uint64_t size) const {
  if (map_ == nullptr || offset >= size_) return;
  static const uint64_t page = static_cast<uint64_t>(::sysconf(_SC_PAGESIZE));
  const uint64_t end = std::min(size_, offset + size);
  const uint64_t first = (offset + page - 1) / page * page;  // whole pages inside the range only
  const uint64_t last = end == size_ ? end : end / page * page;
  if (last <= first) return;
  // A private, read-only file mapping: pages touched again are read back from the file (the page cache).
  ::madvise(static_cast<uint8_t*>(map_) + first, last - first, MADV_DONTNEED);
}

FileSource::~FileSource() {
  if (map_ != nullptr) ::munmap(map_, size_);
}

Status FileSink::open(const std::string& path, std::unique_ptr<FileSink>* out) {
  std::unique_ptr<FileSink> sink(new FileSink());
  sink->path_ = path;
  sink->partial_ = path + ".partial";
  sink->fd_ = ::open(sink->partial_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (sink->fd_ < 0) return Status(StatusCode::kIoError, sink->partial_ + ": cannot create: " + errnoText());
  sink->buffer_.reserve(1 << 20);
  *out = std::move(sink);
  return Status::ok();
}

FileSink::~FileSink() {
  if (fd_ >= 0) {
    (void)flush();
    ::close(fd_);
  }
}

Status FileSink::flush() {
  size_t done = 0;
  while (done < buffer_.size()) {
    const ssize_t n = ::write(fd_, buffer_.data() + done, buffer_.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      return Status(StatusCode::kIoError, partial_ + ": write failed: " + errnoText(), position_);
    }
    done += static_cast<size_t>(n);
  }
  buffer_.clear();
  return Status::ok();
}

Status FileSink::write(const uint8_t* data, size_t size) {
  if (fd_ < 0) return Status(StatusCode::kIoError, path_ + ": write after finish");
  if (buffer_.size() + size > buffer_.capacity()) {
    Status s = flush();
    if (!s) return s;
  }
  if (size >= buffer_.capacity()) {
    size_t done = 0;
    while (done < size) {
      const ssize_t n = ::write(fd_, data + done, size - done);
      if (n < 0) {
        if (errno == EINTR) continue;
        return Status(StatusCode::kIoError, partial_ + ": write failed: " + errnoText(), position_);
      }
      done += static_cast<size_t>(n);
    }
  } else {
    buffer_.insert(buffer_.end(), data, data + size);
  }
  position_ += size;
  return Status::ok();
}

Status FileSink::finish() {
  if (fd_ < 0) return Status(StatusCode::kIoError, path_ + ": finished twice");
  Status s = flush();
  if (!s) return s;
  if (::fsync(fd_) != 0) return Status(StatusCode::kIoError, partial_ + ": fsync failed: " + errnoText());
  ::close(fd_);
  fd_ = -1;
  if (::rename(partial_.c_str(), path_.c_str()) != 0)
    return Status(StatusCode::kIoError, "cannot rename " + partial_ + " to " + path_ + ": " + errnoText());
  return Status::ok();
}

Status writeFile(const std::string& path, const std::string& bytes) {
  std::unique_ptr<FileSink> sink;
  Status s = FileSink::open(path, &sink);
  if (s) s = sink->write(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
  if (s) s = sink->finish();
  if (!s && sink) {
    const std::string partial = sink->partialPath();
    sink.reset();
    ::unlink(partial.c_str());
  }
  return s;
}

}  // namespace mcap
}  // namespace uni_nav
