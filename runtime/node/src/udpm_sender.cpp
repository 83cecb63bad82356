#include "amorph/node/udpm_sender.h"

#include <arpa/inet.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace amorph::node {
namespace {
constexpr uint32_t kMagicShort = 0x4c433032;  // "LC02", as UdpmReceiver reads it
}  // namespace

std::unique_ptr<UdpmSender> UdpmSender::open(const UdpmAddress& address, std::string* error) {
  std::unique_ptr<UdpmSender> s(new UdpmSender());
  auto fail = [&](const char* what) {
    *error = std::string(what) + ": " + std::strerror(errno);
    return nullptr;
  };
  s->fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (s->fd_ < 0) return fail("socket");
  // As LCM's sender: the URL's ttl (0 keeps every datagram on this host), and loopback on, so
  // that receivers on this host hear it too.
  const int ttl = address.ttl, loop = 1;
  if (setsockopt(s->fd_, IPPROTO_IP, IP_MULTICAST_TTL, &ttl, sizeof ttl) != 0)
    return fail("IP_MULTICAST_TTL");
  if (setsockopt(s->fd_, IPPROTO_IP, IP_MULTICAST_LOOP, &loop, sizeof loop) != 0)
    return fail("IP_MULTICAST_LOOP");
  s->to_.sin_family = AF_INET;
  s->to_.sin_port = htons(address.port);
  s->to_.sin_addr = address.group;
  return s;
}

UdpmSender::~UdpmSender() {
  if (fd_ >= 0) ::close(fd_);
}

bool UdpmSender::send(const std::string& channel, const void* data, size_t size) noexcept {
  if (channel.size() > UdpmReceiver::kMaxChannelName ||
      channel.size() + 1 + size > kMaxShortPayload)
    return false;
  const uint32_t header[2] = {htonl(kMagicShort), htonl(sequence_++)};
  iovec parts[3] = {{const_cast<uint32_t*>(header), sizeof header},
                    {const_cast<char*>(channel.c_str()), channel.size() + 1},
                    {const_cast<void*>(data), size}};
  msghdr m{};
  m.msg_name = &to_;
  m.msg_namelen = sizeof to_;
  m.msg_iov = parts;
  m.msg_iovlen = 3;
  const ssize_t sent = ::sendmsg(fd_, &m, 0);
  return sent == static_cast<ssize_t>(sizeof header + channel.size() + 1 + size);
}

}  // namespace amorph::node
