#include "terrains/export.h"

#include <charconv>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <stdexcept>

#include "terrains/atomic_file.h"

namespace springbok::terrains {
namespace {

// Appends the shortest decimal that reads back as exactly `value`.
void AppendNumber(double value, std::string* s) {
  char buf[32];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof(buf), value);
  s->append(buf, end);
}

}  // namespace

TriangleMesh BuildMesh(const Heightfield& hf) {
  const int nx = hf.nx();
  const int ny = hf.ny();
  const int ncx = hf.num_cells_x();
  const int ncy = hf.num_cells_y();
  TriangleMesh mesh;
  bool any_smooth = false;
  for (const Interpolation m : hf.cell_modes()) any_smooth |= (m == Interpolation::kSmooth);
  // Shared grid vertices (index j * nx + i) for the smooth cells.
  if (any_smooth) {
    mesh.vertices.reserve(static_cast<std::size_t>(nx) * ny);
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        const Eigen::Vector2d p = hf.VertexPosition(i, j);
        mesh.vertices.emplace_back(p.x(), p.y(), hf.VertexHeight(i, j));
      }
    }
  }
  // Corner vertex indices of every cell: 00, 10, 01, 11 (x fastest).
  std::vector<std::array<int, 4>> corners(static_cast<std::size_t>(ncx) * ncy);
  for (int j = 0; j < ncy; ++j) {
    for (int i = 0; i < ncx; ++i) {
      std::array<int, 4>& c = corners[static_cast<std::size_t>(j) * ncx + i];
      if (hf.CellMode(i, j) == Interpolation::kSmooth) {
        c = {j * nx + i, j * nx + i + 1, (j + 1) * nx + i, (j + 1) * nx + i + 1};
      } else {
        const double z = hf.VertexHeight(i, j);
        for (int k = 0; k < 4; ++k) {
          const Eigen::Vector2d p = hf.VertexPosition(i + (k & 1), j + (k >> 1));
          c[k] = static_cast<int>(mesh.vertices.size());
          mesh.vertices.emplace_back(p.x(), p.y(), z);
        }
      }
      // Top: two counter-clockwise triangles seen from above.
      mesh.triangles.push_back({c[0], c[1], c[3]});
      mesh.triangles.push_back({c[0], c[3], c[2]});
    }
  }
  const auto z = [&](int v) { return mesh.vertices[static_cast<std::size_t>(v)].z(); };
  // Walls in the vertical plane of a shared edge: cell A's edge (a0, a1) and cell B's (b0, b1),
  // with a0/b0 at one end. One triangle per end whose heights differ; orientation chosen so the
  // normal points away from the higher cell (e.g. +x when A, on the -x side, is higher).
  const auto wall = [&](int a0, int a1, int b0, int b1) {
    if (z(a0) != z(b0)) mesh.triangles.push_back({a0, b0, b1});
    if (z(a1) != z(b1)) mesh.triangles.push_back({a0, b1, a1});
  };
  for (int j = 0; j < ncy; ++j) {
    for (int i = 0; i < ncx; ++i) {
      const std::array<int, 4>& a = corners[static_cast<std::size_t>(j) * ncx + i];
      if (i + 1 < ncx) {  // edge x = x_{i+1}: A's right (10, 11), B's left (00, 01)
        const std::array<int, 4>& b = corners[static_cast<std::size_t>(j) * ncx + i + 1];
        wall(a[1], a[3], b[0], b[2]);
      }
      if (j + 1 < ncy) {  // edge y = y_{j+1}: A's top (01, 11), B's bottom (00, 10), reversed
        const std::array<int, 4>& b = corners[static_cast<std::size_t>(j + 1) * ncx + i];
        wall(a[3], a[2], b[1], b[0]);
      }
    }
  }
  return mesh;
}

PgmInfo WritePgm(const Heightfield& hf, std::ostream& out) {
  PgmInfo info{hf.nx(), hf.ny(), hf.min_height(), hf.max_height()};
  const double range = info.z_max - info.z_min;
  std::string header = "P5\n# springbok heightfield: pixel (col, row) = vertex (i, ny-1-row); z = ";
  header += "z_min + grey / 65535 * (z_max - z_min)\n# z_min=";
  AppendNumber(info.z_min, &header);
  header += " z_max=";
  AppendNumber(info.z_max, &header);
  header += " cell_size=";
  AppendNumber(hf.cell_size(), &header);
  header += '\n';
  header += std::to_string(info.width);
  header += ' ';
  header += std::to_string(info.height);
  header += "\n65535\n";

  std::string pixels;
  pixels.reserve(static_cast<std::size_t>(info.width) * info.height * 2);
  for (int row = 0; row < info.height; ++row) {
    const int j = info.height - 1 - row;
    for (int i = 0; i < info.width; ++i) {
      const double t = range > 0.0 ? (hf.VertexHeight(i, j) - info.z_min) / range : 0.0;
      const auto grey = static_cast<std::uint16_t>(std::lround(65535.0 * t));
      pixels.push_back(static_cast<char>(grey >> 8));
      pixels.push_back(static_cast<char>(grey & 0xff));
    }
  }
  out << header;
  out.write(pixels.data(), static_cast<std::streamsize>(pixels.size()));
  return info;
}

PgmInfo WritePgm(const Heightfield& hf, const std::string& path) {
  std::ofstream out = OpenAtomic(path);
  const PgmInfo info = WritePgm(hf, out);
  CommitAtomic(&out, path);
  return info;
}

ObjInfo WriteObj(const Heightfield& hf, std::ostream& out) {
  const TriangleMesh mesh = BuildMesh(hf);
  std::string line;
  line = "# springbok terrain mesh: world frame, metres, z up\no terrain\n";
  out << line;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    line = "v ";
    AppendNumber(v.x(), &line);
    line += ' ';
    AppendNumber(v.y(), &line);
    line += ' ';
    AppendNumber(v.z(), &line);
    line += '\n';
    out << line;
  }
  for (const std::array<int, 3>& t : mesh.triangles) {
    out << "f " << t[0] + 1 << ' ' << t[1] + 1 << ' ' << t[2] + 1 << '\n';
  }
  return {mesh.vertices.size(), mesh.triangles.size()};
}

ObjInfo WriteObj(const Heightfield& hf, const std::string& path) {
  std::ofstream out = OpenAtomic(path);
  const ObjInfo info = WriteObj(hf, out);
  CommitAtomic(&out, path);
  return info;
}

}  // namespace springbok::terrains
