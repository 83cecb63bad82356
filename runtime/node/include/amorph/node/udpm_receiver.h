// UdpmReceiver: LCM messages read from a udpm:// multicast socket of our own, many datagrams per
// system call, every datagram counted. The receive side of the policy node and of the sim bridge
// on udpm URLs (MessageInput, below, picks it).
//
// Why not LCM's own receive path: LCM 1.3.1 (Debian 12) hands a subscriber one message per
// handle() call, each costing a select, a pipe read, a pipe write and several locks, through a
// per-subscription queue of 31 messages that drops without counting when it is full, and it
// keeps every channel name it ever saw (random names grow its memory without bound). Under a
// flood of 50k messages/s that path fell behind: the robots' observations waited behind the
// garbage or were dropped uncounted (docs/lcm.md, "Floods"). This reader joins the same group and
// port as LCM (SO_REUSEADDR and SO_REUSEPORT, so every LCM program on the host still receives
// everything), reads up to kBatch datagrams per recvmmsg, parses LCM's datagram framing in place
// ("LC02" short messages; "LC03" fragments, reassembled up to max_message_bytes), and hands over
// only the channels asked for. LCM still publishes (one sendmsg, allocation-free) and still
// serves memq://.
//
// Counting: each datagram the socket delivers is counted once: as a handed-over message (a short
// message, or the fragment that completes one; the earlier fragments are `fragments_used`), or
// under the reason it went no further. The kernel's drops at this socket (receive buffer full)
// are its running count (SO_RXQ_OVFL), which arrives with the next datagram read.
// Arrival times: the kernel stamps every datagram it queues on the socket (SO_TIMESTAMPNS, in
// CLOCK_REALTIME); arrival_ns() gives that time in CLOCK_MONOTONIC during the handler call, so a
// receiver that was busy when the message came can still tell when it came (the sim bridge's
// arrival round trip). The two clocks are related by one pair of readings per recvmmsg, so a
// step of the wall clock between a datagram's arrival and its read misplaces that one time.
//
// Cost: open() allocates kBatch datagram buffers of 64 KiB and kPartialMessages reassembly buffers
// of max_message_bytes; drain() allocates nothing. Thread model: one thread drains; stats() may
// be read from any thread (relaxed atomics).
#pragma once

#include <netinet/in.h>

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace lcm {
class LCM;
}

namespace amorph::node {

// The parts of an LCM udpm URL a receiver needs: "udpm://GROUP:PORT?ttl=0&recv_buf_size=N".
struct UdpmAddress {
  in_addr group{};
  uint16_t port = 0;       // host order
  int recv_buf_size = 0;   // SO_RCVBUF to ask for (0: the kernel's default)
  int ttl = 0;             // multicast hops for a sender (UdpmSender); LCM's default is 0
};
// True for "udpm://..." URLs. parse_udpm_url fills *out or says what is wrong; LCM's defaults
// (239.255.76.67:7667) stand for a missing group or port.
bool is_udpm_url(const std::string& url);
bool parse_udpm_url(const std::string& url, UdpmAddress* out, std::string* error);

struct UdpmStats {
  uint64_t datagrams = 0;          // read from the socket
  uint64_t messages = 0;           // complete messages on our channels, handed over
  uint64_t fragments_used = 0;     // fragments of handed-over messages, but their last one
  uint64_t not_lcm = 0;            // too short, wrong magic, channel name unterminated or > 63
  uint64_t other_channel = 0;      // LCM messages (first fragments) on channels not asked for
  uint64_t too_large = 0;          // a message over max_message_bytes, or a truncated datagram
  uint64_t fragments_dropped = 0;  // fragments of messages that never completed here
  uint64_t kernel_drops = 0;       // dropped by the kernel at this socket (SO_RXQ_OVFL)
};

class UdpmReceiver {
 public:
  static constexpr int kBatch = 32;            // datagrams per recvmmsg
  static constexpr int kPartialMessages = 4;   // fragmented messages reassembled at once
  static constexpr size_t kDatagramBytes = 65536;
  static constexpr size_t kMaxChannelName = 63;  // LCM_MAX_CHANNEL_NAME_LENGTH

  // channel: its index in `channels`; data: the message (LCM's encoding, type hash first), valid
  // during the call.
  using Handler = std::function<void(int channel, const uint8_t* data, size_t size)>;

  // Opens the socket; null and *error on failure (no multicast route, bad URL).
  static std::unique_ptr<UdpmReceiver> open(const UdpmAddress& address,
                                            std::vector<std::string> channels,
                                            size_t max_message_bytes, Handler handler,
                                            std::string* error);
  ~UdpmReceiver();

  int fd() const { return fd_; }
  // Reads and handles every datagram waiting, without blocking, at most max_batches recvmmsg
  // calls; returns the datagrams read.
  int drain(int max_batches = 64);
  // During a handler call: when the datagram that completed the message reached the socket [ns,
  // CLOCK_MONOTONIC], from the kernel's timestamp; 0 when the kernel gave none.
  int64_t arrival_ns() const { return arrival_ns_; }
  UdpmStats stats() const;

  UdpmReceiver(const UdpmReceiver&) = delete;
  UdpmReceiver& operator=(const UdpmReceiver&) = delete;

 private:
  struct Partial;
  UdpmReceiver() = default;
  void on_datagram(const uint8_t* data, size_t size, bool truncated, const sockaddr_in& from);
  void on_fragment(const uint8_t* data, size_t size, const sockaddr_in& from);
  int channel_index(const char* name, size_t length) const;
  void drop_partial(Partial& p);

  int fd_ = -1;
  std::vector<std::string> channels_;
  size_t max_message_bytes_ = 0;
  Handler handler_;
  std::vector<uint8_t> buffers_;  // kBatch x kDatagramBytes
  std::unique_ptr<Partial[]> partials_;
  uint64_t partial_clock_ = 0;
  uint32_t last_overflow_ = 0;
  int64_t arrival_ns_ = 0;
  struct Counters {
    std::atomic<uint64_t> datagrams{0}, messages{0}, fragments_used{0}, not_lcm{0},
        other_channel{0}, too_large{0}, fragments_dropped{0}, kernel_drops{0};
  } counters_;
};

// MessageInput: the channels a node or a bridge listens to, read from the right place for the
// URL: a UdpmReceiver on udpm://, LCM's own subscribe and handle on anything else (memq:// in the
// tests, where publisher and subscriber share one LCM instance). One interface, so that the node
// and the bridge do not care which. Not thread-safe: one thread calls fd() / drain().
class MessageInput {
 public:
  using Handler = UdpmReceiver::Handler;
  // lcm: used for the LCM path only (subscribe; it must outlive the input), may publish either way.
  // A borrowed LCM (lcm_is_borrowed: its owner may share it, e.g. memq:// in one process) is
  // always read through LCM; an owned one on a udpm:// url through a UdpmReceiver.
  static std::unique_ptr<MessageInput> create(lcm::LCM* lcm, bool lcm_is_borrowed,
                                              const std::string& url,
                                              std::vector<std::string> channels,
                                              size_t max_message_bytes, Handler handler,
                                              std::string* error);
  virtual ~MessageInput() = default;
  virtual int fd() const = 0;      // readable when something is waiting
  virtual int drain() = 0;         // handles what is waiting now, never blocks; messages handled
  virtual UdpmStats stats() const = 0;  // the udpm path's counts; zeros on LCM's (it keeps none)
  virtual bool counts_datagrams() const = 0;  // true on the udpm path
  // During a handler call: when the message reached the socket [ns, CLOCK_MONOTONIC] on the udpm
  // path (UdpmReceiver::arrival_ns); 0 on LCM's, which does not say.
  virtual int64_t arrival_ns() const = 0;
};

}  // namespace amorph::node
