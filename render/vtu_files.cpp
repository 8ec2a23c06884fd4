#include "render/vtu_files.hpp"

#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkDoubleArray.h>
#include <vtkFieldData.h>
#include <vtkIntArray.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkSmartPointer.h>
#include <vtkTypeInt64Array.h>
#include <vtkUnstructuredGrid.h>
#include <vtkXMLUnstructuredGridWriter.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <unordered_map>
#include <utility>

#include "render/run_renders.hpp"

namespace hopper {

namespace {

namespace fs = std::filesystem;

std::string temporary_name(const std::string& path) {
  std::ostringstream s;
  s << path << ".tmp." << std::hash<std::thread::id>{}(std::this_thread::get_id());
  return s.str();
}

void write_grid(vtkUnstructuredGrid* grid, const std::string& path) {
  const fs::path target(path);
  if (target.has_parent_path()) fs::create_directories(target.parent_path());
  const std::string tmp = temporary_name(path);
  auto writer = vtkSmartPointer<vtkXMLUnstructuredGridWriter>::New();
  writer->SetInputData(grid);
  writer->SetFileName(tmp.c_str());
  writer->SetDataModeToBinary();
  writer->SetCompressorTypeToZLib();
  if (writer->Write() != 1) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw std::runtime_error(path + ": could not write the VTK XML file");
  }
  fs::rename(tmp, target);
}

vtkSmartPointer<vtkDoubleArray> vectors(const char* name, int components, vtkIdType count) {
  auto a = vtkSmartPointer<vtkDoubleArray>::New();
  a->SetName(name);
  a->SetNumberOfComponents(components);
  a->SetNumberOfTuples(count);
  return a;
}

void set3(vtkDoubleArray* a, vtkIdType k, const Eigen::Vector3d& v) {
  const double t[3] = {v.x(), v.y(), v.z()};
  a->SetTypedTuple(k, t);
}

void add_times(vtkUnstructuredGrid* grid, double time, double discharge_time) {
  for (const auto& [name, value] : {std::pair{"TimeValue", time}, {"discharge_time", discharge_time}}) {
    auto a = vtkSmartPointer<vtkDoubleArray>::New();
    a->SetName(name);
    a->SetNumberOfValues(1);
    a->SetValue(0, value);
    grid->GetFieldData()->AddArray(a);
  }
}

vtkSmartPointer<vtkPoints> double_points(vtkIdType count) {
  auto p = vtkSmartPointer<vtkPoints>::New();
  p->SetDataTypeToDouble();
  p->SetNumberOfPoints(count);
  return p;
}

}  // namespace

void write_particles_vtu(const Snapshot& s, const std::string& path) {
  const auto n = static_cast<vtkIdType>(s.id.size());
  auto grid = vtkSmartPointer<vtkUnstructuredGrid>::New();
  auto points = double_points(n);
  auto radius = vectors("radius", 1, n);
  auto velocity = vectors("velocity", 3, n);
  auto spin = vectors("angular_velocity", 3, n);
  auto id = vtkSmartPointer<vtkTypeInt64Array>::New();
  id->SetName("id");
  id->SetNumberOfValues(n);
  auto cells = vtkSmartPointer<vtkCellArray>::New();
  for (vtkIdType k = 0; k < n; ++k) {
    const auto i = static_cast<std::size_t>(k);
    points->SetPoint(k, s.position[i].x(), s.position[i].y(), s.position[i].z());
    radius->SetValue(k, s.radius[i]);
    set3(velocity, k, s.velocity[i]);
    set3(spin, k, s.angular_velocity[i]);
    id->SetValue(k, s.id[i]);
    cells->InsertNextCell(1, &k);
  }
  grid->SetPoints(points);
  grid->SetCells(VTK_VERTEX, cells);
  grid->GetPointData()->AddArray(radius);
  grid->GetPointData()->AddArray(velocity);
  grid->GetPointData()->AddArray(spin);
  grid->GetPointData()->AddArray(id);
  grid->GetPointData()->SetActiveScalars("radius");
  grid->GetPointData()->SetActiveVectors("velocity");
  add_times(grid, s.time, s.discharge_time);
  write_grid(grid, path);
}

void write_contacts_vtu(const Snapshot& s, const std::string& path) {
  if (!s.has_contacts) {
    throw RenderInputError(path + ": the snapshot at discharge time " +
                           time_label(s.discharge_time) +
                           " has no contacts (output.contacts was false)");
  }
  std::unordered_map<std::int64_t, std::size_t> index;
  for (std::size_t i = 0; i < s.id.size(); ++i) index.emplace(s.id[i], i);
  std::vector<const ContactRecord*> kept;
  for (const ContactRecord& r : s.contacts) {
    if (index.count(r.i) && (r.j < 0 || index.count(r.j))) kept.push_back(&r);
  }
  const auto m = static_cast<vtkIdType>(kept.size());
  auto grid = vtkSmartPointer<vtkUnstructuredGrid>::New();
  auto points = double_points(2 * m);
  auto normal = vectors("normal_force", 3, m);
  auto force = vectors("force", 3, m);
  auto torque_i = vectors("torque_i", 3, m);
  auto torque_j = vectors("torque_j", 3, m);
  auto point = vectors("point", 3, m);
  auto ids_i = vtkSmartPointer<vtkTypeInt64Array>::New();
  auto ids_j = vtkSmartPointer<vtkTypeInt64Array>::New();
  auto wall = vtkSmartPointer<vtkIntArray>::New();
  ids_i->SetName("i");
  ids_j->SetName("j");
  wall->SetName("wall");
  ids_i->SetNumberOfValues(m);
  ids_j->SetNumberOfValues(m);
  wall->SetNumberOfValues(m);
  auto cells = vtkSmartPointer<vtkCellArray>::New();
  for (vtkIdType k = 0; k < m; ++k) {
    const ContactRecord& r = *kept[static_cast<std::size_t>(k)];
    const Eigen::Vector3d& a = s.position[index.at(r.i)];
    const Eigen::Vector3d& b = r.j < 0 ? r.point : s.position[index.at(r.j)];
    points->SetPoint(2 * k, a.x(), a.y(), a.z());
    points->SetPoint(2 * k + 1, b.x(), b.y(), b.z());
    const vtkIdType line[2] = {2 * k, 2 * k + 1};
    cells->InsertNextCell(2, line);
    set3(normal, k, r.normal_force);
    set3(force, k, r.force);
    set3(torque_i, k, r.torque_i);
    set3(torque_j, k, r.torque_j);
    set3(point, k, r.point);
    ids_i->SetValue(k, r.i);
    ids_j->SetValue(k, r.j);
    wall->SetValue(k, r.wall);
  }
  grid->SetPoints(points);
  grid->SetCells(VTK_LINE, cells);
  for (vtkAbstractArray* a : std::initializer_list<vtkAbstractArray*>{
           normal, force, torque_i, torque_j, point, ids_i, ids_j, wall}) {
    grid->GetCellData()->AddArray(a);
  }
  grid->GetCellData()->SetActiveVectors("normal_force");
  add_times(grid, s.time, s.discharge_time);
  write_grid(grid, path);
}

void write_fields_vtu(const FieldFrame& f, const std::string& path) {
  const std::size_t nr = f.nr, nz = f.nz;
  const auto n = static_cast<vtkIdType>(nr * nz);
  auto grid = vtkSmartPointer<vtkUnstructuredGrid>::New();
  auto points = double_points(n);
  for (std::size_t iz = 0; iz < nz; ++iz) {
    for (std::size_t ir = 0; ir < nr; ++ir) {
      points->SetPoint(static_cast<vtkIdType>(iz * nr + ir), f.r[ir], 0.0, f.z[iz]);
    }
  }
  auto cells = vtkSmartPointer<vtkCellArray>::New();
  for (std::size_t iz = 0; iz + 1 < nz; ++iz) {
    for (std::size_t ir = 0; ir + 1 < nr; ++ir) {
      const auto p = static_cast<vtkIdType>(iz * nr + ir);
      const auto row = static_cast<vtkIdType>(nr);
      const vtkIdType quad[4] = {p, p + 1, p + 1 + row, p + row};
      cells->InsertNextCell(4, quad);
    }
  }
  grid->SetPoints(points);
  grid->SetCells(VTK_QUAD, cells);
  const auto arrays = frame_arrays(f);
  for (const auto& [name, values] : arrays) {
    if (values->empty()) continue;
    if (n == 0 || values->size() % static_cast<std::size_t>(n) != 0) {
      throw std::runtime_error(path + ": field " + name + " does not match the grid");
    }
    const int comps = static_cast<int>(values->size() / static_cast<std::size_t>(n));
    auto a = vectors(name, comps, n);
    std::copy(values->begin(), values->end(), a->GetPointer(0));
    grid->GetPointData()->AddArray(a);
  }
  add_times(grid, f.time, f.discharge_time);
  write_grid(grid, path);
}

std::string update_pvd(const std::string& run_dir, const std::string& what) {
  // One writer at a time per process: the service may write two files of a run at once.
  static std::mutex pvd_mutex;
  std::lock_guard lock(pvd_mutex);
  const std::string prefix = what + "_";
  std::vector<std::pair<double, std::string>> files;
  for (const fs::directory_entry& e : fs::directory_iterator(run_dir)) {
    const std::string name = e.path().filename().string();
    if (name.size() <= prefix.size() + 4 || name.rfind(prefix, 0) != 0 ||
        name.substr(name.size() - 4) != ".vtu") {
      continue;
    }
    const std::string label = name.substr(prefix.size(), name.size() - prefix.size() - 4);
    char* end = nullptr;
    const double t = std::strtod(label.c_str(), &end);
    if (end == label.c_str() || *end != '\0') continue;
    files.emplace_back(t, name);
  }
  std::sort(files.begin(), files.end());
  std::ostringstream x;
  x << "<?xml version=\"1.0\"?>\n"
    << "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
    << "  <Collection>\n";
  for (const auto& [t, name] : files) {
    char stamp[40];
    std::snprintf(stamp, sizeof stamp, "%.10g", t);
    x << "    <DataSet timestep=\"" << stamp << "\" group=\"\" part=\"0\" file=\"" << name
      << "\"/>\n";
  }
  x << "  </Collection>\n</VTKFile>\n";
  const std::string path = (fs::path(run_dir) / (what + ".pvd")).string();
  const std::string tmp = temporary_name(path);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << x.str();
    if (!out) throw std::runtime_error(path + ": could not write");
  }
  fs::rename(tmp, path);
  return path;
}

}  // namespace hopper
