// particles_T.vtu, contacts_T.vtu, fields_T.vtu read back with VTK's XML reader: counts, array
// names, components and values; the .pvd collections list every file with its time.
#include <gtest/gtest.h>
#include <vtkCellData.h>
#include <vtkDataArray.h>
#include <vtkFieldData.h>
#include <vtkPointData.h>
#include <vtkSmartPointer.h>
#include <vtkUnstructuredGrid.h>
#include <vtkXMLUnstructuredGridReader.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "render/vtu_files.hpp"
#include "tests/render/synthetic.hpp"
#include "tests/support/temp_dir.hpp"

namespace hopper {
namespace {

vtkSmartPointer<vtkUnstructuredGrid> read_vtu(const std::string& path) {
  auto r = vtkSmartPointer<vtkXMLUnstructuredGridReader>::New();
  r->SetFileName(path.c_str());
  r->Update();
  vtkSmartPointer<vtkUnstructuredGrid> g = r->GetOutput();
  return g;
}

void expect_array(vtkFieldData* data, const char* name, int components, vtkIdType tuples) {
  SCOPED_TRACE(name);
  vtkDataArray* a = data->GetArray(name);
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(a->GetNumberOfComponents(), components);
  EXPECT_EQ(a->GetNumberOfTuples(), tuples);
}

std::string text_of(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(RenderVtu, ParticlesReadBackWithTheirArrays) {
  test::TempDir dir("hopper_vtu");
  const Snapshot s = test::synthetic_snapshot();
  const std::string path = (dir.path() / "particles_10.vtu").string();
  write_particles_vtu(s, path);
  EXPECT_NE(text_of(path).find("compressor=\"vtkZLibDataCompressor\""), std::string::npos);
  EXPECT_NE(text_of(path).find("format=\"binary\""), std::string::npos);
  auto g = read_vtu(path);
  ASSERT_EQ(g->GetNumberOfPoints(), 18);
  EXPECT_EQ(g->GetNumberOfCells(), 18);
  vtkPointData* pd = g->GetPointData();
  expect_array(pd, "radius", 1, 18);
  expect_array(pd, "velocity", 3, 18);
  expect_array(pd, "angular_velocity", 3, 18);
  expect_array(pd, "id", 1, 18);
  EXPECT_EQ(pd->GetArray("id")->GetDataTypeSize(), 8);  // int64
  EXPECT_TRUE(pd->GetArray("id")->IsA("vtkTypeInt64Array") || pd->GetArray("id")->IsA("vtkLongLongArray") || pd->GetArray("id")->IsA("vtkLongArray"));
  for (vtkIdType k = 0; k < 18; ++k) {
    const auto i = static_cast<std::size_t>(k);
    double x[3];
    g->GetPoint(k, x);
    EXPECT_DOUBLE_EQ(x[0], s.position[i].x());
    EXPECT_DOUBLE_EQ(x[1], s.position[i].y());
    EXPECT_DOUBLE_EQ(x[2], s.position[i].z());
    EXPECT_DOUBLE_EQ(pd->GetArray("radius")->GetComponent(k, 0), s.radius[i]);
    EXPECT_DOUBLE_EQ(pd->GetArray("velocity")->GetComponent(k, 2), s.velocity[i].z());
    EXPECT_DOUBLE_EQ(pd->GetArray("angular_velocity")->GetComponent(k, 1), s.angular_velocity[i].y());
    EXPECT_EQ(static_cast<std::int64_t>(pd->GetArray("id")->GetComponent(k, 0)), s.id[i]);
  }
  EXPECT_DOUBLE_EQ(g->GetFieldData()->GetArray("TimeValue")->GetComponent(0, 0), s.time);
  EXPECT_DOUBLE_EQ(g->GetFieldData()->GetArray("discharge_time")->GetComponent(0, 0), s.discharge_time);
}

TEST(RenderVtu, ContactsAreLinesWithTheirForces) {
  test::TempDir dir("hopper_vtu");
  const Snapshot s = test::synthetic_snapshot();
  const std::string path = (dir.path() / "contacts_10.vtu").string();
  write_contacts_vtu(s, path);
  auto g = read_vtu(path);
  const auto m = static_cast<vtkIdType>(s.contacts.size());
  ASSERT_EQ(g->GetNumberOfCells(), m);
  EXPECT_EQ(g->GetNumberOfPoints(), 2 * m);
  vtkCellData* cd = g->GetCellData();
  for (const char* name : {"normal_force", "force", "torque_i", "torque_j", "point"}) {
    expect_array(cd, name, 3, m);
  }
  expect_array(cd, "i", 1, m);
  expect_array(cd, "j", 1, m);
  for (vtkIdType k = 0; k < m; ++k) {
    const ContactRecord& r = s.contacts[static_cast<std::size_t>(k)];
    EXPECT_EQ(g->GetCellType(k), VTK_LINE);
    for (int c = 0; c < 3; ++c) {
      EXPECT_DOUBLE_EQ(cd->GetArray("normal_force")->GetComponent(k, c), r.normal_force[c]);
      EXPECT_DOUBLE_EQ(cd->GetArray("force")->GetComponent(k, c), r.force[c]);
    }
    EXPECT_EQ(static_cast<std::int64_t>(cd->GetArray("i")->GetComponent(k, 0)), r.i);
    EXPECT_EQ(static_cast<std::int64_t>(cd->GetArray("j")->GetComponent(k, 0)), r.j);
    // The line's ends: centre of i, centre of j or the wall contact point.
    double a[3], b[3];
    g->GetPoint(2 * k, a);
    g->GetPoint(2 * k + 1, b);
    const Vec3 pi = s.position[static_cast<std::size_t>(r.i)];
    const Vec3 pj = r.j < 0 ? r.point : s.position[static_cast<std::size_t>(r.j)];
    for (int c = 0; c < 3; ++c) {
      EXPECT_DOUBLE_EQ(a[c], pi[c]);
      EXPECT_DOUBLE_EQ(b[c], pj[c]);
    }
  }
  Snapshot none = s;
  none.has_contacts = false;
  EXPECT_THROW(write_contacts_vtu(none, (dir.path() / "c.vtu").string()), std::runtime_error);
}

TEST(RenderVtu, FieldsOnTheHalfPlaneUnderTheirNames) {
  test::TempDir dir("hopper_vtu");
  FieldFrame f = test::synthetic_frame();
  f.spin_supply.clear();  // an absent field stays absent
  const std::string path = (dir.path() / "fields_10.vtu").string();
  write_fields_vtu(f, path);
  auto g = read_vtu(path);
  const auto n = static_cast<vtkIdType>(f.nr * f.nz);
  ASSERT_EQ(g->GetNumberOfPoints(), n);
  EXPECT_EQ(g->GetNumberOfCells(), static_cast<vtkIdType>((f.nr - 1) * (f.nz - 1)));
  vtkPointData* pd = g->GetPointData();
  expect_array(pd, "density", 1, n);
  expect_array(pd, "velocity", 3, n);
  expect_array(pd, "angular_velocity", 3, n);
  for (const char* t : {"stress", "stress_kinetic", "stress_contact", "stress_wall", "couple_stress",
                        "couple_stress_kinetic", "couple_stress_contact", "couple_stress_wall"}) {
    expect_array(pd, t, 9, n);
  }
  EXPECT_EQ(pd->GetArray("spin_supply"), nullptr);
  const std::size_t iz = 7, ir = 3, p = iz * f.nr + ir;
  double x[3];
  g->GetPoint(static_cast<vtkIdType>(p), x);
  EXPECT_DOUBLE_EQ(x[0], f.r[ir]);
  EXPECT_DOUBLE_EQ(x[1], 0.0);
  EXPECT_DOUBLE_EQ(x[2], f.z[iz]);
  EXPECT_DOUBLE_EQ(pd->GetArray("density")->GetComponent(static_cast<vtkIdType>(p), 0), f.density[p]);
  for (int c = 0; c < 9; ++c) {
    EXPECT_DOUBLE_EQ(pd->GetArray("stress")->GetComponent(static_cast<vtkIdType>(p), c),
                     f.stress[p * 9 + static_cast<std::size_t>(c)]);
  }
}

TEST(RenderVtu, PvdListsEveryFileWithItsTime) {
  test::TempDir dir("hopper_vtu");
  Snapshot s = test::synthetic_snapshot();
  for (const char* label : {"10", "2.5", "60"}) {
    write_particles_vtu(s, (dir.path() / (std::string("particles_") + label + ".vtu")).string());
  }
  write_contacts_vtu(s, (dir.path() / "contacts_10.vtu").string());
  const std::string pvd = update_pvd(dir.path().string(), "particles");
  EXPECT_EQ(pvd, (dir.path() / "particles.pvd").string());
  const std::string x = text_of(pvd);
  EXPECT_NE(x.find("type=\"Collection\""), std::string::npos);
  const std::regex entry("timestep=\"([^\"]+)\"[^>]*file=\"([^\"]+)\"");
  std::vector<std::pair<std::string, std::string>> found;
  for (auto it = std::sregex_iterator(x.begin(), x.end(), entry); it != std::sregex_iterator(); ++it) {
    found.emplace_back((*it)[1], (*it)[2]);
    EXPECT_TRUE(std::filesystem::exists(dir.path() / (*it)[2].str())) << (*it)[2];
  }
  const std::vector<std::pair<std::string, std::string>> want = {
      {"2.5", "particles_2.5.vtu"}, {"10", "particles_10.vtu"}, {"60", "particles_60.vtu"}};
  EXPECT_EQ(found, want);  // ascending time; contacts_10.vtu not listed
}

}  // namespace
}  // namespace hopper
