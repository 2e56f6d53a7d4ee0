// Helpers shared by the phone server tests (phone_server_test, phone_websocket_test): keys, a small real JPEG, a
// blocking loopback TCP connection for peers that do not follow the protocol.
#pragma once

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <cstdint>
#include <cstring>
#include <vector>

#include "uni_nav/phone/jpeg.h"

namespace uni_nav {
namespace phone {
namespace test {

inline std::vector<uint8_t> keyA() { return std::vector<uint8_t>(32, 0x5A); }
inline std::vector<uint8_t> keyB() { return std::vector<uint8_t>(32, 0xA5); }

/// A 16x16 grey JPEG (quality 80).
inline std::vector<uint8_t> smallJpeg(uint8_t shade) {
  std::vector<uint8_t> bgr(16 * 16 * 3, shade), jpeg;
  EXPECT_TRUE(encodeJpeg(bgr.data(), 16, 16, 48, 80, &jpeg));
  return jpeg;
}

/// A plain blocking TCP socket connected to 127.0.0.1:port.
inline int rawConnect(uint16_t port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a;
  std::memset(&a, 0, sizeof(a));
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  EXPECT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
  return fd;
}

}  // namespace test
}  // namespace phone
}  // namespace uni_nav
