// UdpmSender: LCM messages sent to a udpm:// group from a socket of our own, for a thread that
// must not take a lock (the sim bridge's stepping threads, amorph/sim/bridge.h).
//
// Why not LCM's publish: it is one sendmsg too, but under the LCM instance's transmit mutex
// (a lock on the real-time path, and glib allocates that mutex on the instance's first publish).
// This sender writes the same datagram LCM 1.3's lcm_udpm_publish writes for a short message
// ("LC02": magic, sequence number, the channel name and its NUL, the message, in one sendmsg) to
// the URL's group and port with its ttl and multicast loopback on, so every LCM receiver (LCM's
// own, UdpmReceiver) reads it as LCM's. Messages too long for one datagram (LCM fragments them)
// are refused: send() returns false and sends nothing.
//
// Cost: open() makes and sets up the socket; send() allocates nothing, takes no lock and makes
// one system call (sendmsg). Thread model: one thread per sender (its sequence counter is plain).
// Failure: open() returns null and says why (a bad URL, a socket option refused).
#pragma once

#include <netinet/in.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "amorph/node/udpm_receiver.h"

namespace amorph::node {

class UdpmSender {
 public:
  // The most a short LCM message carries: its channel name, the NUL and the message
  // (LCM_SHORT_MESSAGE_MAX_SIZE of LCM 1.3 on Linux; LCM fragments longer ones).
  static constexpr size_t kMaxShortPayload = 65499;

  static std::unique_ptr<UdpmSender> open(const UdpmAddress& address, std::string* error);
  ~UdpmSender();
  UdpmSender(const UdpmSender&) = delete;
  UdpmSender& operator=(const UdpmSender&) = delete;

  // Sends `size` bytes on `channel` (at most UdpmReceiver::kMaxChannelName bytes) in one
  // datagram; false when they do not fit one or sendmsg did not send them all.
  bool send(const std::string& channel, const void* data, size_t size) noexcept;

 private:
  UdpmSender() = default;
  int fd_ = -1;
  sockaddr_in to_{};
  uint32_t sequence_ = 0;
};

}  // namespace amorph::node
