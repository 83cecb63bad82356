// A fresh directory under /tmp for one test, removed with everything in it when the object goes.
// Test support only.
#pragma once

#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace amorph::testing {

class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "amorph_test") {
    std::string tmpl = "/tmp/" + prefix + ".XXXXXX";
    path_ = mkdtemp(tmpl.data());
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  // Writes `text` to `name` (a path relative to the directory; its folders must exist).
  std::string write(const std::string& name, const std::string& text) const {
    const std::string p = path_ + "/" + name;
    std::ofstream(p, std::ios::binary) << text;
    return p;
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

}  // namespace amorph::testing
