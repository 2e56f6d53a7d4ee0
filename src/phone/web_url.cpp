// The page's URL, this machine's addresses and the QR code (phone_receiver_node prints them at start).
#include <arpa/inet.h>
#include <fcntl.h>
#include <ifaddrs.h>
#include <net/if.h>
#include <netinet/in.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstring>

#include "uni_nav/phone/websocket.h"

namespace uni_nav {
namespace phone {

std::string phonePageUrl(const std::string& host, uint16_t port, const std::vector<uint8_t>& key, bool tls) {
  static const char hex[] = "0123456789abcdef";
  std::string k;
  for (uint8_t b : key) {
    k += hex[b >> 4];
    k += hex[b & 15];
  }
  const std::string h = host.find(':') != std::string::npos ? "[" + host + "]" : host;
  return std::string(tls ? "https://" : "http://") + h + ":" + std::to_string(port) + "/#key=" + k;
}

std::vector<std::string> localIpv4Addresses() {
  std::vector<std::string> out;
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) return out;
  for (ifaddrs* i = list; i; i = i->ifa_next) {
    if (!i->ifa_addr || i->ifa_addr->sa_family != AF_INET) continue;
    if (!(i->ifa_flags & IFF_UP) || (i->ifa_flags & IFF_LOOPBACK)) continue;
    char buf[INET_ADDRSTRLEN];
    const auto* a = reinterpret_cast<const sockaddr_in*>(i->ifa_addr);
    if (inet_ntop(AF_INET, &a->sin_addr, buf, sizeof(buf))) out.emplace_back(buf);
  }
  freeifaddrs(list);
  return out;
}

Status printQrCode(const std::string& text, int out_fd) {
  int in[2];
  if (pipe2(in, O_CLOEXEC) != 0) return Status(StatusCode::kIoError, std::string("pipe: ") + std::strerror(errno));
  const pid_t pid = fork();
  if (pid < 0) {
    ::close(in[0]);
    ::close(in[1]);
    return Status(StatusCode::kIoError, std::string("fork: ") + std::strerror(errno));
  }
  if (pid == 0) {
    dup2(in[0], 0);
    dup2(out_fd, 1);
    const int devnull = ::open("/dev/null", O_WRONLY);
    if (devnull >= 0) dup2(devnull, 2);
    execlp("qrencode", "qrencode", "-t", "UTF8", "-m", "2", "-o", "-", static_cast<char*>(nullptr));
    _exit(127);
  }
  ::close(in[0]);
  struct sigaction ignore {}, old {};
  ignore.sa_handler = SIG_IGN;
  sigaction(SIGPIPE, &ignore, &old);  // qrencode may exit before reading it all
  size_t off = 0;
  while (off < text.size()) {
    const ssize_t n = ::write(in[1], text.data() + off, text.size() - off);
    if (n <= 0 && errno != EINTR) break;
    if (n > 0) off += static_cast<size_t>(n);
  }
  ::close(in[1]);
  sigaction(SIGPIPE, &old, nullptr);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFEXITED(status) && WEXITSTATUS(status) == 127) {
    return Status(StatusCode::kIoError, "qrencode is not installed (apt-get install qrencode)");
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) return Status(StatusCode::kIoError, "qrencode failed");
  return Status::ok();
}

}  // namespace phone
}  // namespace uni_nav
