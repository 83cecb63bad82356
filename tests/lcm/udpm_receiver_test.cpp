// The node's own udpm reader (amorph/node/udpm_receiver.h) against LCM's sender, inside a network
// namespace of the test's own: what LCM publishes arrives byte for byte, short or fragmented;
// every datagram that is not a whole message on our channels is counted by reason; the URL
// parser. The truth is LCM itself: its publish() writes the framing this reader parses, and its
// receive path reads what our own sender (UdpmSender) writes. The kernel's arrival times come
// with each message.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <random>
#include <thread>

#include <lcm/lcm-cpp.hpp>

#include "amorph/clock.h"
#include "amorph/node/udpm_receiver.h"
#include "amorph/node/udpm_sender.h"
#include "lcm/netns.h"

namespace amorph::node {
namespace {

using namespace std::chrono_literals;

struct Received {
  int channel;
  std::vector<uint8_t> bytes;
};

class UdpmReceiverTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string netns = amorph::testing::enter_private_network_namespace();
    ASSERT_EQ(netns, "") << netns;
    ASSERT_TRUE(amorph::testing::only_loopback());
    std::string error;
    ASSERT_TRUE(parse_udpm_url(amorph::testing::kNamespacedUdpm, &address_, &error)) << error;
    receiver_ = UdpmReceiver::open(
        address_, {"AMORPH_A", "AMORPH_B"}, kMaxMessage,
        [this](int channel, const uint8_t* data, size_t size) {
          got_.push_back({channel, std::vector<uint8_t>(data, data + size)});
        },
        &error);
    ASSERT_TRUE(receiver_) << error;
    lcm_ = std::make_unique<lcm::LCM>(amorph::testing::kNamespacedUdpm);
    ASSERT_TRUE(lcm_->good());
  }
  // Runs `send` while another thread drains, as the node's receive thread does (a message of
  // several 64 KiB fragments does not fit the socket's default buffer unless someone reads), then
  // drains until `n` messages arrived or a second passed.
  template <typename F>
  void send_while_draining(F send, size_t n) {
    std::atomic<bool> stop{false};
    std::thread reader([&] {
      while (!stop) {
        receiver_->drain();
        std::this_thread::sleep_for(100us);
      }
    });
    send();
    std::this_thread::sleep_for(50ms);
    stop = true;
    reader.join();
    drain_until(n);
  }
  // Drains until `n` messages arrived or a second passed.
  void drain_until(size_t n) {
    const auto end = std::chrono::steady_clock::now() + 1s;
    while (got_.size() < n && std::chrono::steady_clock::now() < end) {
      receiver_->drain();
      std::this_thread::sleep_for(1ms);
    }
    receiver_->drain();
  }
  // A raw datagram to the group, as anyone on the network could send.
  void send_raw(const std::vector<uint8_t>& bytes) {
    const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    ASSERT_GE(fd, 0);
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(address_.port);
    to.sin_addr = address_.group;
    const unsigned char ttl = 0;
    setsockopt(fd, IPPROTO_IP, IP_MULTICAST_TTL, &ttl, sizeof ttl);
    EXPECT_EQ(::sendto(fd, bytes.data(), bytes.size(), 0, reinterpret_cast<sockaddr*>(&to),
                       sizeof to),
              static_cast<ssize_t>(bytes.size()));
    ::close(fd);
  }
  static std::vector<uint8_t> random_bytes(size_t n, uint32_t seed) {
    std::mt19937 rng(seed);
    std::vector<uint8_t> b(n);
    for (auto& x : b) x = static_cast<uint8_t>(rng());
    return b;
  }

  // Two fragments at most in these tests: more than that, sent back to back, would not fit the
  // kernel's default socket buffer (212 KiB) before the reader thread gets to them.
  static constexpr size_t kMaxMessage = 120'000;
  UdpmAddress address_;
  std::unique_ptr<UdpmReceiver> receiver_;
  std::unique_ptr<lcm::LCM> lcm_;
  std::vector<Received> got_;
};

TEST_F(UdpmReceiverTest, WhatLcmPublishesArrivesByteForByteShortOrFragmented) {
  // 1 byte, a typical observation, one just under and one over LCM's short-message limit
  // (65499 bytes with the channel name), and the largest message this receiver takes.
  const std::vector<size_t> sizes = {1, 620, 65400, 70000, kMaxMessage};
  std::vector<std::vector<uint8_t>> sent;
  for (size_t i = 0; i < sizes.size(); ++i) sent.push_back(random_bytes(sizes[i], i));
  send_while_draining(
      [&] {
        for (size_t i = 0; i < sent.size(); ++i) {
          EXPECT_EQ(lcm_->publish(i % 2 ? "AMORPH_B" : "AMORPH_A", sent[i].data(),
                                  static_cast<unsigned>(sent[i].size())),
                    0);
          std::this_thread::sleep_for(5ms);
        }
      },
      sent.size());
  ASSERT_EQ(got_.size(), sent.size());
  for (size_t i = 0; i < sent.size(); ++i) {
    EXPECT_EQ(got_[i].channel, static_cast<int>(i % 2)) << i;
    EXPECT_EQ(got_[i].bytes, sent[i]) << "message " << i << " of " << sizes[i] << " bytes";
  }
  const UdpmStats s = receiver_->stats();
  EXPECT_EQ(s.messages, sent.size());
  // 70000 and 120000 bytes: 2 fragments each (65487 payload bytes each, the channel in the
  // first).
  EXPECT_EQ(s.fragments_used, 1u + 1u);
  EXPECT_EQ(s.datagrams, s.messages + s.fragments_used);
  EXPECT_EQ(s.not_lcm + s.other_channel + s.too_large + s.fragments_dropped + s.kernel_drops, 0u);
}

TEST_F(UdpmReceiverTest, EveryOtherDatagramIsCountedByReason) {
  const auto payload = random_bytes(100, 9);
  const auto big = random_bytes(kMaxMessage + 1, 3);
  // A short-message header, then 100 bytes with no zero.
  const uint8_t short_header[] = {'L', 'C', '0', '2', 0, 0, 0, 1};
  std::vector<uint8_t> unterminated(sizeof short_header + 100, 'x');
  std::copy(std::begin(short_header), std::end(short_header), unterminated.begin());
  // Fragment 1 of 2 of a 65546-byte message, whose fragment 0 never came.
  const uint8_t long_header[] = {'L', 'C', '0', '3', 0, 0, 0, 9, 0, 1, 0, 10,
                                 0, 0, 0xff, 0xcf, 0, 1, 0, 2};
  std::vector<uint8_t> orphan(sizeof long_header + 50, 'y');
  std::copy(std::begin(long_header), std::end(long_header), orphan.begin());
  send_while_draining(
      [&] {
        lcm_->publish("SOMEONE_ELSE", payload.data(), 100);  // other_channel
        // too_large: its first fragment of 2 refused, the other an orphan
        lcm_->publish("AMORPH_A", big.data(), static_cast<unsigned>(big.size()));
        send_raw({1, 2, 3});               // not_lcm: too short
        send_raw(random_bytes(200, 4));    // not_lcm: no LCM magic
        send_raw(unterminated);            // not_lcm: the channel name never ends
        send_raw(orphan);                  // fragments_dropped
        lcm_->publish("AMORPH_B", payload.data(), 100);  // and one good message after
      },
      1);
  const UdpmStats s = receiver_->stats();
  ASSERT_EQ(got_.size(), 1u);
  EXPECT_EQ(got_[0].channel, 1);
  EXPECT_EQ(s.other_channel, 1u);
  EXPECT_EQ(s.too_large, 1u);
  EXPECT_EQ(s.not_lcm, 3u);
  EXPECT_EQ(s.fragments_dropped, 1u + 1u);
  EXPECT_EQ(s.kernel_drops, 0u);
  EXPECT_EQ(s.messages, 1u);
  EXPECT_EQ(s.datagrams, s.messages + s.fragments_used + s.not_lcm + s.other_channel +
                             s.too_large + s.fragments_dropped)
      << "every datagram counted once";
}

TEST_F(UdpmReceiverTest, AFloodIsCountedToTheLastDatagram) {
  // More than the socket buffer holds while nobody reads: the kernel drops some, and says how
  // many (SO_RXQ_OVFL) with the next datagram it delivers; what it delivered plus what it
  // dropped is what was sent.
  const auto payload = random_bytes(600, 5);
  const int kSent = 20000;
  for (int i = 0; i < kSent; ++i)
    ASSERT_EQ(lcm_->publish("AMORPH_A", payload.data(), 600), 0);
  drain_until(kSent);
  ASSERT_EQ(lcm_->publish("AMORPH_B", payload.data(), 600), 0);  // carries the count
  const size_t before = got_.size();
  drain_until(before + 1);
  ASSERT_EQ(got_.back().channel, 1);
  const UdpmStats s = receiver_->stats();
  EXPECT_GT(s.kernel_drops, 0u) << "the test needs a flood the socket buffer cannot hold";
  EXPECT_EQ(s.datagrams + s.kernel_drops, static_cast<uint64_t>(kSent) + 1);
  EXPECT_EQ(s.messages, s.datagrams);
}

// UdpmSender writes LCM's short-message datagram: LCM's own receive path (a subscription on an
// LCM instance, nothing of ours) and this reader both get the bytes, on the right channel; a
// message that does not fit one datagram is refused, nothing sent.
TEST_F(UdpmReceiverTest, WhatOurSenderSendsLcmReceivesByteForByte) {
  std::string error;
  auto sender = UdpmSender::open(address_, &error);
  ASSERT_TRUE(sender) << error;
  std::vector<std::pair<std::string, std::vector<uint8_t>>> heard;
  struct Listener {
    std::vector<std::pair<std::string, std::vector<uint8_t>>>* heard;
    void on(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
      const auto* p = static_cast<const uint8_t*>(rbuf->data);
      heard->push_back({channel, std::vector<uint8_t>(p, p + rbuf->data_size)});
    }
  } listener{&heard};
  lcm::Subscription* sub = lcm_->subscribe("AMORPH_.*", &Listener::on, &listener);
  ASSERT_TRUE(sub);
  const std::vector<size_t> sizes = {1, 620, 2520, UdpmSender::kMaxShortPayload - 9};
  std::vector<std::vector<uint8_t>> sent;
  for (size_t i = 0; i < sizes.size(); ++i) {
    sent.push_back(random_bytes(sizes[i], 40 + static_cast<uint32_t>(i)));
    ASSERT_TRUE(sender->send(i % 2 ? "AMORPH_B" : "AMORPH_A", sent[i].data(), sent[i].size())) << i;
    std::this_thread::sleep_for(5ms);
  }
  // One byte too many for a datagram with this channel name: refused, and nothing goes out.
  const auto too_big = random_bytes(UdpmSender::kMaxShortPayload - 8, 9);
  EXPECT_FALSE(sender->send("AMORPH_A", too_big.data(), too_big.size()));
  drain_until(sent.size());
  const auto end = std::chrono::steady_clock::now() + 2s;
  while (heard.size() < sent.size() && std::chrono::steady_clock::now() < end) lcm_->handleTimeout(50);
  lcm_->unsubscribe(sub);
  ASSERT_EQ(heard.size(), sent.size());
  ASSERT_EQ(got_.size(), sent.size());
  for (size_t i = 0; i < sent.size(); ++i) {
    EXPECT_EQ(heard[i].first, i % 2 ? "AMORPH_B" : "AMORPH_A") << i;
    EXPECT_EQ(heard[i].second, sent[i]) << "LCM's receiver, message " << i;
    EXPECT_EQ(got_[i].channel, static_cast<int>(i % 2));
    EXPECT_EQ(got_[i].bytes, sent[i]) << "our receiver, message " << i;
  }
  EXPECT_EQ(receiver_->stats().messages, sent.size()) << "the refused one was never sent";
}

// arrival_ns() is when the datagram reached the socket, not when it was read: a message read
// 30 ms after it was sent says it came within the send call (up to the error of relating the
// kernel's wall-clock stamp to CLOCK_MONOTONIC, far under a millisecond).
TEST_F(UdpmReceiverTest, EachMessageSaysWhenItArrived) {
  constexpr int64_t kClockSlackNs = 1'000'000;
  std::vector<int64_t> arrived, handled;
  std::string error;
  std::unique_ptr<UdpmReceiver> r;
  r = UdpmReceiver::open(
      address_, {"AMORPH_T"}, 1000,
      [&](int, const uint8_t*, size_t) {
        arrived.push_back(r->arrival_ns());
        handled.push_back(monotonic_ns());
      },
      &error);
  ASSERT_TRUE(r) << error;
  const auto payload = random_bytes(64, 2);
  std::vector<int64_t> before, after;
  for (int i = 0; i < 5; ++i) {
    before.push_back(monotonic_ns());
    ASSERT_EQ(lcm_->publish("AMORPH_T", payload.data(), 64), 0);
    after.push_back(monotonic_ns());
    std::this_thread::sleep_for(30ms);
  }
  for (int i = 0; i < 100 && arrived.size() < 5; ++i) {
    r->drain();
    std::this_thread::sleep_for(1ms);
  }
  ASSERT_EQ(arrived.size(), 5u);
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_GE(arrived[i], before[i] - kClockSlackNs) << i;
    EXPECT_LE(arrived[i], after[i] + kClockSlackNs) << i;
    EXPECT_LT(arrived[i], handled[i]) << i;
  }
  EXPECT_EQ(r->arrival_ns(), 0) << "outside a handler call there is no message";
}

TEST(UdpmUrl, IsParsedLikeLcmsAndRefusedWhenWrong) {
  UdpmAddress a;
  std::string error;
  ASSERT_TRUE(parse_udpm_url("udpm://239.1.2.3:5000?ttl=0&recv_buf_size=4096", &a, &error));
  char text[INET_ADDRSTRLEN];
  inet_ntop(AF_INET, &a.group, text, sizeof text);
  EXPECT_STREQ(text, "239.1.2.3");
  EXPECT_EQ(a.port, 5000);
  EXPECT_EQ(a.recv_buf_size, 4096);
  EXPECT_EQ(a.ttl, 0);
  ASSERT_TRUE(parse_udpm_url("udpm://239.1.2.3:5000?ttl=1", &a, &error));
  EXPECT_EQ(a.ttl, 1);
  ASSERT_TRUE(parse_udpm_url("udpm://", &a, &error));
  inet_ntop(AF_INET, &a.group, text, sizeof text);
  EXPECT_STREQ(text, "239.255.76.67");
  EXPECT_EQ(a.port, 7667);
  for (const char* bad : {"memq://", "udpm://10.0.0.1:7667", "udpm://239.1.2.3:0",
                          "udpm://239.1.2.3:70000", "udpm://nonsense", "udpm://239.1.2.3:7x",
                          "udpm://239.1.2.3:7667?recv_buf_size=-1", "udpm://239.1.2.3:7667?ttl=256",
                          "udpm://239.1.2.3:7667?ttl=x"}) {
    EXPECT_FALSE(parse_udpm_url(bad, &a, &error)) << bad;
    EXPECT_FALSE(error.empty()) << bad;
  }
}

}  // namespace
}  // namespace amorph::node
