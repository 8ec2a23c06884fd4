// Two run directories compared to the bit: series.csv, every snapshot and every fields frame
// (all their arrays and attributes, read back through io/), and every image and VTK file, byte
// for byte. What "the same result as the run never interrupted" means (SPEC.md hopper resume).
#pragma once

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "io/fields_h5.hpp"
#include "io/snapshot_h5.hpp"
#include "tests/support/text_file.hpp"

namespace hopper::test {

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

inline bool same_contacts(const std::vector<ContactRecord>& a, const std::vector<ContactRecord>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t k = 0; k < a.size(); ++k) {
    const ContactRecord &x = a[k], &y = b[k];
    if (x.i != y.i || x.j != y.j || x.wall != y.wall || x.force != y.force ||
        x.normal_force != y.normal_force || x.torque_i != y.torque_i || x.torque_j != y.torque_j ||
        x.point != y.point) {
      return false;
    }
  }
  return true;
}

// The files of a run directory that a run writes as results (not its status or checkpoint).
inline std::set<std::string> result_files(const std::filesystem::path& dir) {
  std::set<std::string> out;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string rel = std::filesystem::relative(e.path(), dir).string();
    const std::string ext = e.path().extension().string();
    if (ext == ".png" || ext == ".vtu" || ext == ".pvd") out.insert(rel);
  }
  return out;
}

inline void expect_same_run(const std::filesystem::path& a, const std::filesystem::path& b,
                            const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(slurp(a / "series.csv"), slurp(b / "series.csv")) << "series.csv";

  const std::string sa = (a / "snapshots.h5").string(), sb = (b / "snapshots.h5").string();
  ASSERT_EQ(std::filesystem::exists(sa), std::filesystem::exists(sb));
  if (std::filesystem::exists(sa)) {
    const std::vector<SnapshotInfo> ia = list_snapshots(sa), ib = list_snapshots(sb);
    ASSERT_EQ(ia.size(), ib.size()) << "snapshots";
    for (std::size_t k = 0; k < ia.size(); ++k) {
      ASSERT_EQ(ia[k].key, ib[k].key);
      const Snapshot x = read_snapshot(sa, ia[k].key), y = read_snapshot(sb, ib[k].key);
      EXPECT_TRUE(x.time == y.time && x.discharge_time == y.discharge_time && x.step == y.step &&
                  same_bits(x.id, y.id) && same_bits(x.radius, y.radius) &&
                  same_bits(x.position, y.position) && same_bits(x.velocity, y.velocity) &&
                  same_bits(x.angular_velocity, y.angular_velocity) &&
                  x.has_contacts == y.has_contacts && same_contacts(x.contacts, y.contacts))
          << "snapshot " << ia[k].key << " at t = " << x.time;
    }
  }

  const std::string fa = (a / "fields.h5").string(), fb = (b / "fields.h5").string();
  ASSERT_EQ(std::filesystem::exists(fa), std::filesystem::exists(fb));
  if (std::filesystem::exists(fa)) {
    const std::vector<FieldFrameInfo> ia = list_field_frames(fa), ib = list_field_frames(fb);
    ASSERT_EQ(ia.size(), ib.size()) << "fields frames";
    for (std::size_t k = 0; k < ia.size(); ++k) {
      const StoredFieldFrame x = read_field_frame(fa, ia[k].key), y = read_field_frame(fb, ib[k].key);
      const FieldFrame &p = x.frame, &q = y.frame;
      EXPECT_TRUE(p.time == q.time && p.discharge_time == q.discharge_time &&
                  x.attributes.samples == y.attributes.samples &&
                  x.attributes.complete == y.attributes.complete && same_bits(p.density, q.density) &&
                  same_bits(p.velocity, q.velocity) &&
                  same_bits(p.angular_velocity, q.angular_velocity) &&
                  same_bits(p.spin_supply, q.spin_supply) && same_bits(p.stress, q.stress) &&
                  same_bits(p.stress_kinetic, q.stress_kinetic) &&
                  same_bits(p.stress_contact, q.stress_contact) &&
                  same_bits(p.stress_wall, q.stress_wall) && same_bits(p.couple_stress, q.couple_stress))
          << "fields frame " << ia[k].key << " at discharge time " << p.discharge_time;
    }
  }

  const std::set<std::string> ra = result_files(a), rb = result_files(b);
  EXPECT_EQ(ra, rb) << "images and VTK files";
  for (const std::string& f : ra) {
    if (rb.count(f)) {
      EXPECT_EQ(slurp(a / f), slurp(b / f)) << f;
    }
  }
}

}  // namespace hopper::test
