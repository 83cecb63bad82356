// A private network namespace for tests that use LCM's udpm provider: only the loopback device,
// up, with a route for multicast (224.0.0.0/4) on it, so that LCM's traffic cannot leave it.
// Call enter_private_network_namespace() while the process has one thread (it moves only the
// calling thread; threads and children made afterwards inherit the namespace).
#pragma once

#include <arpa/inet.h>
#include <net/if.h>
#include <net/route.h>
#include <netinet/in.h>
#include <sched.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

namespace amorph::testing {

// The udpm URL every namespaced test uses: ttl=0, so not even a route could carry it off-host.
inline const char* kNamespacedUdpm = "udpm://239.255.76.67:7667?ttl=0";

// Returns "" on success, else what failed. Idempotent within a process.
inline std::string enter_private_network_namespace() {
  static std::string result = [] () -> std::string {
    if (unshare(CLONE_NEWNET) != 0)
      return std::string("unshare(CLONE_NEWNET) failed: ") + std::strerror(errno) +
             " (the LCM udpm tests need root or CAP_SYS_ADMIN to make their own namespace)";
    const int fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (fd < 0) return std::string("socket: ") + std::strerror(errno);
    ifreq ifr{};
    std::strncpy(ifr.ifr_name, "lo", IFNAMSIZ - 1);
    std::string error;
    if (ioctl(fd, SIOCGIFFLAGS, &ifr) != 0) error = "SIOCGIFFLAGS lo";
    ifr.ifr_flags |= IFF_UP | IFF_RUNNING;
    if (error.empty() && ioctl(fd, SIOCSIFFLAGS, &ifr) != 0) error = "SIOCSIFFLAGS lo up";
    rtentry rt{};
    auto* dst = reinterpret_cast<sockaddr_in*>(&rt.rt_dst);
    auto* mask = reinterpret_cast<sockaddr_in*>(&rt.rt_genmask);
    dst->sin_family = mask->sin_family = AF_INET;
    dst->sin_addr.s_addr = inet_addr("224.0.0.0");
    mask->sin_addr.s_addr = inet_addr("240.0.0.0");
    rt.rt_flags = RTF_UP;
    char dev[] = "lo";
    rt.rt_dev = dev;
    if (error.empty() && ioctl(fd, SIOCADDRT, &rt) != 0) error = "SIOCADDRT 224.0.0.0/4 dev lo";
    if (!error.empty()) error += std::string(": ") + std::strerror(errno);
    close(fd);
    return error;
  }();
  return result;
}

// True when no interface but lo exists: the check a test makes before it opens udpm.
inline bool only_loopback() {
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) return false;
  bool only_lo = true;
  for (int index = 1; index < 64; ++index) {
    ifreq ifr{};
    ifr.ifr_ifindex = index;
    if (ioctl(fd, SIOCGIFNAME, &ifr) == 0 && std::strcmp(ifr.ifr_name, "lo") != 0) only_lo = false;
  }
  close(fd);
  return only_lo;
}

}  // namespace amorph::testing
