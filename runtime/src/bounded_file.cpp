#include "amorph/bounded_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace amorph {

BoundedRead read_bounded_file(const std::string& path, size_t max_bytes) {
  BoundedRead r;
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    r.error = std::strerror(errno);
    return r;
  }
  struct FdCloser {
    int fd;
    ~FdCloser() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    r.error = std::strerror(errno);
    return r;
  }
  if (S_ISDIR(st.st_mode)) {
    r.error = "it is a directory";
    return r;
  }
  if (!S_ISREG(st.st_mode)) {
    r.error = "not a regular file";
    return r;
  }
  const auto size = static_cast<unsigned long long>(st.st_size);
  if (size > max_bytes) {
    r.error = "it is " + std::to_string(size) + " bytes, over the " + std::to_string(max_bytes) +
              "-byte limit";
    return r;
  }
  r.text.assign(static_cast<size_t>(size), '\0');
  size_t done = 0;
  while (done < r.text.size()) {
    const ssize_t n = ::read(fd, r.text.data() + done, r.text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      r.error = n < 0 ? std::strerror(errno) : "read error (the file shrank while it was read?)";
      r.text.clear();
      return r;
    }
    done += static_cast<size_t>(n);
  }
  r.mode = st.st_mode;
  r.ok = true;
  return r;
}

}  // namespace amorph
