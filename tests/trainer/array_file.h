// A named-array file for exchanging test data with the PyTorch reference script
// (tests/trainer/torch_reference.py reads and writes the same format):
//   "AMORPH-ARRAYS 1\n", then one line per array "<name> <ndim> <d0> ... <dn-1>\n", "END\n",
//   then every array's float32 values, little-endian, in the order of the lines.
#pragma once

#include <cstdint>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace amorph::testing {

struct NamedArray {
  std::vector<int64_t> shape;
  std::vector<float> data;
};

using ArrayMap = std::map<std::string, NamedArray>;

inline void write_arrays(const std::string& path, const ArrayMap& arrays) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw std::runtime_error("cannot write " + path);
  out << "AMORPH-ARRAYS 1\n";
  for (const auto& [name, a] : arrays) {
    int64_t n = 1;
    for (int64_t d : a.shape) n *= d;
    if (n != static_cast<int64_t>(a.data.size()))
      throw std::runtime_error("array " + name + ": shape and data disagree");
    out << name << " " << a.shape.size();
    for (int64_t d : a.shape) out << " " << d;
    out << "\n";
  }
  out << "END\n";
  for (const auto& [name, a] : arrays)
    out.write(reinterpret_cast<const char*>(a.data.data()),
              static_cast<std::streamsize>(a.data.size() * sizeof(float)));
  if (!out) throw std::runtime_error("cannot write " + path);
}

inline ArrayMap read_arrays(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::string line;
  std::getline(in, line);
  if (line != "AMORPH-ARRAYS 1") throw std::runtime_error(path + ": not an array file");
  std::vector<std::pair<std::string, std::vector<int64_t>>> heads;
  while (std::getline(in, line) && line != "END") {
    std::istringstream ls(line);
    std::string name;
    size_t ndim = 0;
    ls >> name >> ndim;
    std::vector<int64_t> shape(ndim);
    for (int64_t& d : shape) ls >> d;
    if (!ls) throw std::runtime_error(path + ": bad header line '" + line + "'");
    heads.emplace_back(name, shape);
  }
  ArrayMap arrays;
  for (auto& [name, shape] : heads) {
    int64_t n = 1;
    for (int64_t d : shape) n *= d;
    NamedArray a{shape, std::vector<float>(static_cast<size_t>(n))};
    in.read(reinterpret_cast<char*>(a.data.data()),
            static_cast<std::streamsize>(n * sizeof(float)));
    if (!in) throw std::runtime_error(path + ": truncated at array " + name);
    arrays[name] = std::move(a);
  }
  return arrays;
}

}  // namespace amorph::testing
