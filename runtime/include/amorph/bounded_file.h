// Reading a small file from a path a user gave, without trusting what the path names: a FIFO
// must not hang the open, a device must not be read forever, a huge file must not be copied
// before its size is known. Used for MJCF bodies, key files and other inputs that fit in memory.
// Allocates (the returned text); not real-time; thread-safe.
#pragma once

#include <sys/types.h>

#include <cstddef>
#include <string>

namespace amorph {

struct BoundedRead {
  bool ok = false;
  std::string text;    // the file's bytes (on success)
  std::string error;   // why not: "not a regular file", "it is N bytes, over the M-byte limit", errno text
  mode_t mode = 0;     // st_mode of the opened file (on success), for permission checks
};

// Opens `path` O_NONBLOCK, refuses anything but a regular file and files over max_bytes (both
// from fstat of the opened descriptor, before a byte is read), then reads the whole file.
BoundedRead read_bounded_file(const std::string& path, size_t max_bytes);

}  // namespace amorph
