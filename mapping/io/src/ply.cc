#include "clearance/mapping/io/ply.h"

#include <cmath>
#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

namespace clearance::io {
namespace {

enum class Format { kAscii, kLittle, kBig };
// A header's element count is only a claim: memory is reserved up to this many entries and then
// grows with the data actually read, so a corrupt count ends in "truncated", not in bad_alloc.
constexpr size_t kMaxReserve = size_t{1} << 22;
enum class Scalar { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

struct Property {
  std::string name;
  Scalar type{Scalar::kFloat32};
  bool is_list{false};
  Scalar count_type{Scalar::kUint8};
};

struct Element {
  std::string name;
  size_t count{0};
  std::vector<Property> properties;
};

bool ParseScalar(const std::string& s, Scalar* out) {
  static const std::pair<const char*, Scalar> kNames[] = {
      {"char", Scalar::kInt8},      {"int8", Scalar::kInt8},       {"uchar", Scalar::kUint8},
      {"uint8", Scalar::kUint8},    {"short", Scalar::kInt16},     {"int16", Scalar::kInt16},
      {"ushort", Scalar::kUint16},  {"uint16", Scalar::kUint16},   {"int", Scalar::kInt32},
      {"int32", Scalar::kInt32},    {"uint", Scalar::kUint32},     {"uint32", Scalar::kUint32},
      {"float", Scalar::kFloat32},  {"float32", Scalar::kFloat32}, {"double", Scalar::kFloat64},
      {"float64", Scalar::kFloat64}};
  for (const auto& [name, type] : kNames) {
    if (s == name) {
      *out = type;
      return true;
    }
  }
  return false;
}

size_t ScalarSize(Scalar s) {
  switch (s) {
    case Scalar::kInt8:
    case Scalar::kUint8:
      return 1;
    case Scalar::kInt16:
    case Scalar::kUint16:
      return 2;
    case Scalar::kInt32:
    case Scalar::kUint32:
    case Scalar::kFloat32:
      return 4;
    case Scalar::kFloat64:
      return 8;
  }
  return 4;
}

// Reads values of any PLY type, as double, from ascii tokens or binary bytes.
class ValueReader {
 public:
  ValueReader(std::istream& in, Format format) : in_(in), format_(format) {}

  bool Read(Scalar type, double* out) {
    if (format_ == Format::kAscii) return static_cast<bool>(in_ >> *out);
    unsigned char bytes[8];
    const size_t n = ScalarSize(type);
    if (!in_.read(reinterpret_cast<char*>(bytes), static_cast<std::streamsize>(n))) return false;
    const bool need_swap = (format_ == Format::kBig) == (std::endian::native == std::endian::little);
    if (need_swap) std::reverse(bytes, bytes + n);
    switch (type) {
      case Scalar::kInt8:
        *out = static_cast<int8_t>(bytes[0]);
        break;
      case Scalar::kUint8:
        *out = bytes[0];
        break;
      case Scalar::kInt16:
        *out = Load<int16_t>(bytes);
        break;
      case Scalar::kUint16:
        *out = Load<uint16_t>(bytes);
        break;
      case Scalar::kInt32:
        *out = Load<int32_t>(bytes);
        break;
      case Scalar::kUint32:
        *out = Load<uint32_t>(bytes);
        break;
      case Scalar::kFloat32:
        *out = Load<float>(bytes);
        break;
      case Scalar::kFloat64:
        *out = Load<double>(bytes);
        break;
    }
    return true;
  }

 private:
  template <typename T>
  static T Load(const unsigned char* b) {
    T v;
    std::memcpy(&v, b, sizeof(T));
    return v;
  }
  std::istream& in_;
  Format format_;
};

}  // namespace

Status WritePly(const std::string& path, const TriangleMesh& mesh) {
  std::ofstream out(path, std::ios::binary);
  if (!out) return NotFound(path + ": cannot open for writing");
  const bool normals = mesh.normals.size() == mesh.vertices.size() && !mesh.vertices.empty();
  out << "ply\nformat binary_little_endian 1.0\ncomment written by clearance\n";
  out << "element vertex " << mesh.vertices.size() << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (normals) out << "property float nx\nproperty float ny\nproperty float nz\n";
  out << "element face " << mesh.triangles.size() << "\nproperty list uchar int vertex_indices\nend_header\n";
  static_assert(std::endian::native == std::endian::little, "the PLY writer assumes a little-endian host");
  std::vector<float> row;
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    row.assign(mesh.vertices[i].data(), mesh.vertices[i].data() + 3);
    if (normals) row.insert(row.end(), mesh.normals[i].data(), mesh.normals[i].data() + 3);
    out.write(reinterpret_cast<const char*>(row.data()), static_cast<std::streamsize>(row.size() * sizeof(float)));
  }
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const uint8_t n = 3;
    out.write(reinterpret_cast<const char*>(&n), 1);
    const int32_t idx[3] = {t[0], t[1], t[2]};
    out.write(reinterpret_cast<const char*>(idx), sizeof(idx));
  }
  out.flush();
  if (!out) return Internal(path + ": write failed");
  return Status::Ok();
}

Expected<TriangleMesh> ReadPly(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFound(path + ": cannot open PLY file");
  std::string line;
  if (!std::getline(in, line) || line.substr(0, 3) != "ply")
    return DataLoss(path + ": not a PLY file (no 'ply' magic)");
  Format format = Format::kAscii;
  bool have_format = false;
  std::vector<Element> elements;
  int line_no = 1;
  while (true) {
    if (!std::getline(in, line)) return DataLoss(path + ": PLY header ends before end_header");
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    const std::string where = path + ":" + std::to_string(line_no) + ": ";
    if (word == "end_header") break;
    if (word == "comment" || word == "obj_info" || word.empty()) continue;
    if (word == "format") {
      std::string f;
      ls >> f;
      if (f == "ascii") {
        format = Format::kAscii;
      } else if (f == "binary_little_endian") {
        format = Format::kLittle;
      } else if (f == "binary_big_endian") {
        format = Format::kBig;
      } else {
        return DataLoss(where + "unknown PLY format '" + f + "'");
      }
      have_format = true;
    } else if (word == "element") {
      Element e;
      long long count = -1;
      ls >> e.name >> count;
      if (!ls || count < 0) return DataLoss(where + "bad element line '" + line + "'");
      e.count = static_cast<size_t>(count);
      elements.push_back(e);
    } else if (word == "property") {
      if (elements.empty()) return DataLoss(where + "property before any element");
      Property p;
      std::string type;
      ls >> type;
      if (type == "list") {
        std::string count_type, item_type;
        ls >> count_type >> item_type >> p.name;
        if (!ParseScalar(count_type, &p.count_type) || !ParseScalar(item_type, &p.type)) {
          return DataLoss(where + "bad list property '" + line + "'");
        }
        p.is_list = true;
      } else {
        ls >> p.name;
        if (!ParseScalar(type, &p.type)) return DataLoss(where + "unknown property type '" + type + "'");
      }
      elements.back().properties.push_back(p);
    } else {
      return DataLoss(where + "unexpected header line '" + line + "'");
    }
  }
  if (!have_format) return DataLoss(path + ": PLY header has no format line");

  TriangleMesh mesh;
  ValueReader reader(in, format);
  for (const Element& e : elements) {
    if (e.name == "vertex") {
      int ix = -1, iy = -1, iz = -1, inx = -1, iny = -1, inz = -1;
      for (size_t i = 0; i < e.properties.size(); ++i) {
        const std::string& n = e.properties[i].name;
        if (n == "x") ix = static_cast<int>(i);
        if (n == "y") iy = static_cast<int>(i);
        if (n == "z") iz = static_cast<int>(i);
        if (n == "nx") inx = static_cast<int>(i);
        if (n == "ny") iny = static_cast<int>(i);
        if (n == "nz") inz = static_cast<int>(i);
      }
      if (ix < 0 || iy < 0 || iz < 0) return DataLoss(path + ": vertex element lacks x, y or z");
      const bool normals = inx >= 0 && iny >= 0 && inz >= 0;
      mesh.vertices.reserve(std::min<size_t>(e.count, kMaxReserve));
      std::vector<double> values(e.properties.size());
      for (size_t v = 0; v < e.count; ++v) {
        for (size_t i = 0; i < e.properties.size(); ++i) {
          const Property& p = e.properties[i];
          double count = 0;
          if (p.is_list) {
            if (!reader.Read(p.count_type, &count))
              return DataLoss(path + ": truncated vertex data at vertex " + std::to_string(v));
            if (!(count >= 0 && count <= 1e6))
              return DataLoss(path + ": bad list length at vertex " + std::to_string(v));
            double skip;
            for (int k = 0; k < static_cast<int>(count); ++k) {
              if (!reader.Read(p.type, &skip)) return DataLoss(path + ": truncated vertex data");
            }
            continue;
          }
          if (!reader.Read(p.type, &values[i])) {
            return DataLoss(path + ": truncated vertex data at vertex " + std::to_string(v) + " of " +
                            std::to_string(e.count));
          }
        }
        mesh.vertices.emplace_back(values[ix], values[iy], values[iz]);
        if (normals) mesh.normals.emplace_back(values[inx], values[iny], values[inz]);
      }
    } else if (e.name == "face") {
      int list_index = -1;
      for (size_t i = 0; i < e.properties.size(); ++i) {
        if (e.properties[i].is_list &&
            (e.properties[i].name == "vertex_indices" || e.properties[i].name == "vertex_index")) {
          list_index = static_cast<int>(i);
        }
      }
      if (list_index < 0) return DataLoss(path + ": face element lacks a vertex_indices list");
      mesh.triangles.reserve(std::min<size_t>(e.count, kMaxReserve));
      std::vector<int> poly;
      for (size_t f = 0; f < e.count; ++f) {
        for (size_t i = 0; i < e.properties.size(); ++i) {
          const Property& p = e.properties[i];
          double value = 0;
          if (!p.is_list) {
            if (!reader.Read(p.type, &value))
              return DataLoss(path + ": truncated face data at face " + std::to_string(f));
            continue;
          }
          double count = 0;
          if (!reader.Read(p.count_type, &count) || !(count >= 0 && count <= 1e6)) {
            return DataLoss(path + ": truncated or bad face data at face " + std::to_string(f));
          }
          poly.clear();
          const bool indices = static_cast<int>(i) == list_index;
          for (int k = 0; k < static_cast<int>(count); ++k) {
            if (!reader.Read(p.type, &value))
              return DataLoss(path + ": truncated face data at face " + std::to_string(f));
            if (!indices) continue;
            // Checked as a double before the cast: a float, huge or NaN index is out of range.
            if (!(value >= 0 && value < static_cast<double>(mesh.vertices.size())) || value != std::floor(value)) {
              return DataLoss(path + ": face " + std::to_string(f) + " has vertex index " + std::to_string(value) +
                              " out of range (" + std::to_string(mesh.vertices.size()) + " vertices)");
            }
            poly.push_back(static_cast<int>(value));
          }
          if (!indices) continue;
          for (size_t k = 1; k + 1 < poly.size(); ++k) mesh.triangles.emplace_back(poly[0], poly[k], poly[k + 1]);
        }
      }
    } else {
      // Unknown element: skip its data (none without properties, however many it counts: the
      // fuzzer's 10^18 empty records spun here).
      for (size_t r = 0; r < e.count && !e.properties.empty(); ++r) {
        for (const Property& p : e.properties) {
          double value = 0, count = 1;
          if (p.is_list && !reader.Read(p.count_type, &count))
            return DataLoss(path + ": truncated " + e.name + " data");
          if (!(count >= 0 && count <= 1e6)) return DataLoss(path + ": bad list length in " + e.name + " data");
          for (int k = 0; k < static_cast<int>(count); ++k) {
            if (!reader.Read(p.type, &value)) return DataLoss(path + ": truncated " + e.name + " data");
          }
        }
      }
    }
  }
  return mesh;
}

}  // namespace clearance::io
