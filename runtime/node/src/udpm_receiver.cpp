#include "amorph/node/udpm_receiver.h"

#include <arpa/inet.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <time.h>

#include <cerrno>
#include <cstring>

#include <lcm/lcm-cpp.hpp>

#include "amorph/printable.h"

namespace amorph::node {
namespace {

// LCM's datagram framing (lcm/udpm_util.h of LCM 1.3.1), all fields big-endian.
constexpr uint32_t kMagicShort = 0x4c433032;  // "LC02": header, channel, NUL, the message
constexpr uint32_t kMagicLong = 0x4c433033;   // "LC03": one fragment of a longer message
constexpr size_t kShortHeader = 8;            // magic, sequence
constexpr size_t kLongHeader = 20;            // magic, sequence, size, offset, number, count
constexpr const char* kDefaultGroup = "239.255.76.67";
constexpr uint16_t kDefaultPort = 7667;

uint32_t be32(const uint8_t* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | p[3];
}
uint16_t be16(const uint8_t* p) { return static_cast<uint16_t>((p[0] << 8) | p[1]); }

// The channel name at `p` (at most kMaxChannelName bytes, NUL-terminated within `size`); its
// length, or -1.
long channel_length(const uint8_t* p, size_t size) {
  const size_t limit = std::min(size, UdpmReceiver::kMaxChannelName + 1);
  const void* nul = std::memchr(p, 0, limit);
  return nul ? static_cast<const uint8_t*>(nul) - p : -1;
}

}  // namespace

bool is_udpm_url(const std::string& url) { return url.rfind("udpm://", 0) == 0; }

bool parse_udpm_url(const std::string& url, UdpmAddress* out, std::string* error) {
  if (!is_udpm_url(url)) {
    *error = "not a udpm:// URL";
    return false;
  }
  const std::string rest = url.substr(7);
  const size_t q = rest.find('?');
  const std::string target = rest.substr(0, q);
  const std::string options = q == std::string::npos ? "" : rest.substr(q + 1);
  const size_t colon = target.find(':');
  const std::string host = target.substr(0, colon);
  UdpmAddress a;
  if (inet_pton(AF_INET, host.empty() ? kDefaultGroup : host.c_str(), &a.group) != 1 ||
      !IN_MULTICAST(ntohl(a.group.s_addr))) {
    *error = "'" + printable(host, 64) + "' is not an IPv4 multicast group";
    return false;
  }
  a.port = kDefaultPort;
  if (colon != std::string::npos) {
    char* end = nullptr;
    const long port = std::strtol(target.c_str() + colon + 1, &end, 10);
    if (*end != '\0' || port < 1 || port > 65535) {
      *error = "bad port in '" + printable(target, 64) + "'";
      return false;
    }
    a.port = static_cast<uint16_t>(port);
  }
  size_t at = 0;
  while (at < options.size()) {
    size_t amp = options.find('&', at);
    if (amp == std::string::npos) amp = options.size();
    const std::string kv = options.substr(at, amp - at);
    at = amp + 1;
    if (kv.rfind("recv_buf_size=", 0) == 0) {
      char* end = nullptr;
      const long v = std::strtol(kv.c_str() + 14, &end, 0);
      if (*end != '\0' || v < 0 || v > (1L << 30)) {
        *error = "bad recv_buf_size in '" + printable(kv, 64) + "'";
        return false;
      }
      a.recv_buf_size = static_cast<int>(v);
    } else if (kv.rfind("ttl=", 0) == 0) {
      char* end = nullptr;
      const long v = std::strtol(kv.c_str() + 4, &end, 10);
      if (*end != '\0' || v < 0 || v > 255) {
        *error = "bad ttl in '" + printable(kv, 64) + "'";
        return false;
      }
      a.ttl = static_cast<int>(v);
    }  // transmit_only concerns LCM's own receive thread
  }
  *out = a;
  return true;
}

struct UdpmReceiver::Partial {
  bool used = false;
  sockaddr_in from{};
  uint32_t sequence = 0;
  int channel = -1;
  uint32_t size = 0;
  uint16_t expected = 0, received = 0;
  size_t bytes = 0;
  uint64_t last_use = 0;
  std::vector<uint8_t> data;  // max_message_bytes, allocated at open()
};

std::unique_ptr<UdpmReceiver> UdpmReceiver::open(const UdpmAddress& address,
                                                 std::vector<std::string> channels,
                                                 size_t max_message_bytes, Handler handler,
                                                 std::string* error) {
  std::unique_ptr<UdpmReceiver> r(new UdpmReceiver());
  r->channels_ = std::move(channels);
  r->max_message_bytes_ = max_message_bytes;
  r->handler_ = std::move(handler);
  auto fail = [&](const char* what) {
    *error = std::string(what) + ": " + std::strerror(errno);
    return nullptr;
  };
  r->fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (r->fd_ < 0) return fail("socket");
  const int one = 1;
  if (setsockopt(r->fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one) != 0)
    return fail("SO_REUSEADDR");
  if (setsockopt(r->fd_, SOL_SOCKET, SO_REUSEPORT, &one, sizeof one) != 0)
    return fail("SO_REUSEPORT");
  // The kernel's count of datagrams it dropped at this socket, with every datagram read.
  if (setsockopt(r->fd_, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof one) != 0)
    return fail("SO_RXQ_OVFL");
  // The kernel's receive time of every datagram, for arrival_ns().
  if (setsockopt(r->fd_, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one) != 0)
    return fail("SO_TIMESTAMPNS");
  if (address.recv_buf_size > 0 &&
      setsockopt(r->fd_, SOL_SOCKET, SO_RCVBUF, &address.recv_buf_size,
                 sizeof address.recv_buf_size) != 0)
    return fail("SO_RCVBUF");
  // Bound to the group, not to any address: unicast datagrams to the port do not reach us.
  sockaddr_in bind_to{};
  bind_to.sin_family = AF_INET;
  bind_to.sin_port = htons(address.port);
  bind_to.sin_addr = address.group;
  if (::bind(r->fd_, reinterpret_cast<const sockaddr*>(&bind_to), sizeof bind_to) != 0)
    return fail("bind");
  ip_mreq join{};
  join.imr_multiaddr = address.group;
  join.imr_interface.s_addr = htonl(INADDR_ANY);
  if (setsockopt(r->fd_, IPPROTO_IP, IP_ADD_MEMBERSHIP, &join, sizeof join) != 0)
    return fail("joining the multicast group (is there a multicast route? see docs/lcm.md)");
  r->buffers_.resize(kBatch * kDatagramBytes);
  r->partials_.reset(new Partial[kPartialMessages]);
  for (int i = 0; i < kPartialMessages; ++i) r->partials_[i].data.resize(max_message_bytes);
  return r;
}

UdpmReceiver::~UdpmReceiver() {
  if (fd_ >= 0) ::close(fd_);
}

int UdpmReceiver::channel_index(const char* name, size_t length) const {
  for (size_t i = 0; i < channels_.size(); ++i)
    if (channels_[i].size() == length && std::memcmp(channels_[i].data(), name, length) == 0)
      return static_cast<int>(i);
  return -1;
}

int UdpmReceiver::drain(int max_batches) {
  mmsghdr headers[kBatch];
  iovec iov[kBatch];
  sockaddr_in from[kBatch];
  alignas(cmsghdr) char control[kBatch][CMSG_SPACE(sizeof(uint32_t)) + CMSG_SPACE(sizeof(timespec))];
  int total = 0;
  for (int batch = 0; batch < max_batches; ++batch) {
    for (int i = 0; i < kBatch; ++i) {
      iov[i] = {buffers_.data() + static_cast<size_t>(i) * kDatagramBytes, kDatagramBytes};
      headers[i] = {};
      headers[i].msg_hdr.msg_iov = &iov[i];
      headers[i].msg_hdr.msg_iovlen = 1;
      headers[i].msg_hdr.msg_name = &from[i];
      headers[i].msg_hdr.msg_namelen = sizeof from[i];
      headers[i].msg_hdr.msg_control = control[i];
      headers[i].msg_hdr.msg_controllen = sizeof control[i];
    }
    const int n = ::recvmmsg(fd_, headers, kBatch, MSG_DONTWAIT, nullptr);
    if (n <= 0) break;
    counters_.datagrams.fetch_add(static_cast<uint64_t>(n), std::memory_order_relaxed);
    // The kernel stamps in CLOCK_REALTIME; this is how far it is ahead of CLOCK_MONOTONIC now.
    timespec real{}, mono{};
    clock_gettime(CLOCK_REALTIME, &real);
    clock_gettime(CLOCK_MONOTONIC, &mono);
    const int64_t real_minus_mono = (static_cast<int64_t>(real.tv_sec) - mono.tv_sec) * 1'000'000'000 +
                                    (real.tv_nsec - mono.tv_nsec);
    for (int i = 0; i < n; ++i) {
      const msghdr& h = headers[i].msg_hdr;
      arrival_ns_ = 0;
      for (cmsghdr* c = CMSG_FIRSTHDR(&h); c; c = CMSG_NXTHDR(const_cast<msghdr*>(&h), c)) {
        if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMPNS) {
          timespec stamp{};
          std::memcpy(&stamp, CMSG_DATA(c), sizeof stamp);
          arrival_ns_ = static_cast<int64_t>(stamp.tv_sec) * 1'000'000'000 + stamp.tv_nsec -
                        real_minus_mono;
        }
        if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_RXQ_OVFL) {
          uint32_t overflow = 0;
          std::memcpy(&overflow, CMSG_DATA(c), sizeof overflow);
          // A running total for the socket (it wraps at 2^32): add what is new.
          counters_.kernel_drops.fetch_add(overflow - last_overflow_, std::memory_order_relaxed);
          last_overflow_ = overflow;
        }
      }
      on_datagram(static_cast<const uint8_t*>(iov[i].iov_base), headers[i].msg_len,
                  (h.msg_flags & MSG_TRUNC) != 0, from[i]);
    }
    arrival_ns_ = 0;
    total += n;
    if (n < kBatch) break;
  }
  return total;
}

void UdpmReceiver::on_datagram(const uint8_t* p, size_t size, bool truncated,
                               const sockaddr_in& from) {
  if (truncated) {
    counters_.too_large.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  if (size < kShortHeader) {
    counters_.not_lcm.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  const uint32_t magic = be32(p);
  if (magic == kMagicLong) return on_fragment(p, size, from);
  if (magic != kMagicShort) {
    counters_.not_lcm.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  const long length = channel_length(p + kShortHeader, size - kShortHeader);
  if (length < 0) {
    counters_.not_lcm.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  const int channel = channel_index(reinterpret_cast<const char*>(p + kShortHeader),
                                    static_cast<size_t>(length));
  if (channel < 0) {
    counters_.other_channel.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  const size_t at = kShortHeader + static_cast<size_t>(length) + 1;
  if (size - at > max_message_bytes_) {
    counters_.too_large.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  counters_.messages.fetch_add(1, std::memory_order_relaxed);
  handler_(channel, p + at, size - at);
}

void UdpmReceiver::drop_partial(Partial& p) {
  counters_.fragments_dropped.fetch_add(p.received, std::memory_order_relaxed);
  p.used = false;
}

void UdpmReceiver::on_fragment(const uint8_t* p, size_t size, const sockaddr_in& from) {
  if (size < kLongHeader) {
    counters_.not_lcm.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  const uint32_t sequence = be32(p + 4), message_size = be32(p + 8), offset = be32(p + 12);
  const uint16_t number = be16(p + 16), count = be16(p + 18);
  const uint8_t* data = p + kLongHeader;
  size_t length = size - kLongHeader;
  auto same_sender = [&](const Partial& q) {
    return q.used && q.from.sin_addr.s_addr == from.sin_addr.s_addr &&
           q.from.sin_port == from.sin_port;
  };
  // LCM sends one message's fragments back to back: a sender's earlier partial message that is
  // not this one will never complete.
  Partial* partial = nullptr;
  for (int i = 0; i < kPartialMessages; ++i) {
    Partial& q = partials_[i];
    if (!same_sender(q)) continue;
    if (q.sequence == sequence && q.size == message_size && number != 0) partial = &q;
    else drop_partial(q);  // superseded (or its first fragment again: start over)
  }
  if (!partial) {
    if (number != 0) {  // its first fragment was lost, evicted or refused
      counters_.fragments_dropped.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    const long name = channel_length(data, length);
    if (name < 0) {
      counters_.not_lcm.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    const int channel = channel_index(reinterpret_cast<const char*>(data), static_cast<size_t>(name));
    if (channel < 0) {
      counters_.other_channel.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    if (message_size > max_message_bytes_ || count < 2) {
      counters_.too_large.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    Partial* slot = &partials_[0];  // a free one, else the least recently used
    for (int i = 0; i < kPartialMessages; ++i) {
      if (!partials_[i].used) {
        slot = &partials_[i];
        break;
      }
      if (partials_[i].last_use < slot->last_use) slot = &partials_[i];
    }
    if (slot->used) drop_partial(*slot);
    slot->used = true;
    slot->from = from;
    slot->sequence = sequence;
    slot->channel = channel;
    slot->size = message_size;
    slot->expected = count;
    slot->received = 0;
    slot->bytes = 0;
    partial = slot;
    data += name + 1;
    length -= static_cast<size_t>(name) + 1;
  }
  if (offset > partial->size || length > partial->size - offset || number >= partial->expected) {
    drop_partial(*partial);
    counters_.fragments_dropped.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  std::memcpy(partial->data.data() + offset, data, length);
  partial->last_use = ++partial_clock_;
  ++partial->received;
  partial->bytes += length;
  if (partial->received < partial->expected) return;
  if (partial->bytes != partial->size) {  // a fragment came twice and another never
    drop_partial(*partial);
    return;
  }
  counters_.fragments_used.fetch_add(partial->received - 1u, std::memory_order_relaxed);
  counters_.messages.fetch_add(1, std::memory_order_relaxed);
  partial->used = false;
  handler_(partial->channel, partial->data.data(), partial->size);
}

UdpmStats UdpmReceiver::stats() const {
  UdpmStats s;
  auto get = [](const std::atomic<uint64_t>& a) { return a.load(std::memory_order_relaxed); };
  s.datagrams = get(counters_.datagrams);
  s.messages = get(counters_.messages);
  s.fragments_used = get(counters_.fragments_used);
  s.not_lcm = get(counters_.not_lcm);
  s.other_channel = get(counters_.other_channel);
  s.too_large = get(counters_.too_large);
  s.fragments_dropped = get(counters_.fragments_dropped);
  s.kernel_drops = get(counters_.kernel_drops);
  return s;
}

namespace {

class UdpmInput final : public MessageInput {
 public:
  explicit UdpmInput(std::unique_ptr<UdpmReceiver> r) : receiver_(std::move(r)) {}
  int fd() const override { return receiver_->fd(); }
  int drain() override { return receiver_->drain(); }
  UdpmStats stats() const override { return receiver_->stats(); }
  bool counts_datagrams() const override { return true; }
  int64_t arrival_ns() const override { return receiver_->arrival_ns(); }

 private:
  std::unique_ptr<UdpmReceiver> receiver_;
};

// LCM's own path: one subscription per channel, handle() while something is waiting.
class LcmInput final : public MessageInput {
 public:
  LcmInput(lcm::LCM* lcm, Handler handler) : lcm_(lcm), handler_(std::move(handler)) {}
  ~LcmInput() override {
    for (auto& s : subscriptions_) lcm_->unsubscribe(s.subscription);
  }
  bool subscribe(const std::vector<std::string>& channels) {
    subscriptions_.reserve(channels.size());
    for (size_t i = 0; i < channels.size(); ++i) {
      subscriptions_.push_back({this, static_cast<int>(i), nullptr});
      Subscription& s = subscriptions_.back();
      s.subscription = lcm_->subscribe(channels[i], &Subscription::on_message, &s);
      if (!s.subscription) return false;
    }
    return true;
  }
  int fd() const override { return lcm_->getFileno(); }
  int drain() override {
    pollfd p{lcm_->getFileno(), POLLIN, 0};
    int n = 0;
    while (::poll(&p, 1, 0) > 0 && lcm_->handle() == 0) ++n;
    return n;
  }
  UdpmStats stats() const override { return {}; }
  bool counts_datagrams() const override { return false; }
  int64_t arrival_ns() const override { return 0; }

 private:
  struct Subscription {
    LcmInput* input;
    int channel;
    lcm::Subscription* subscription;
    void on_message(const lcm::ReceiveBuffer* rbuf, const std::string&) {
      input->handler_(channel, static_cast<const uint8_t*>(rbuf->data), rbuf->data_size);
    }
  };
  lcm::LCM* lcm_;
  Handler handler_;
  std::vector<Subscription> subscriptions_;  // reserved: addresses stay valid
};

}  // namespace

std::unique_ptr<MessageInput> MessageInput::create(lcm::LCM* lcm, bool lcm_is_borrowed,
                                                   const std::string& url,
                                                   std::vector<std::string> channels,
                                                   size_t max_message_bytes, Handler handler,
                                                   std::string* error) {
  if (!lcm_is_borrowed && is_udpm_url(url)) {
    UdpmAddress address;
    if (!parse_udpm_url(url, &address, error)) return nullptr;
    auto r = UdpmReceiver::open(address, std::move(channels), max_message_bytes,
                                std::move(handler), error);
    if (!r) return nullptr;
    return std::make_unique<UdpmInput>(std::move(r));
  }
  auto input = std::make_unique<LcmInput>(lcm, std::move(handler));
  if (!input->subscribe(channels)) {
    *error = "LCM subscribe failed";
    return nullptr;
  }
  return input;
}

}  // namespace amorph::node
