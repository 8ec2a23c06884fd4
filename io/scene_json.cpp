#include "io/scene_json.hpp"

#include "sim/contact/hooke_normal.hpp"
#include "sim/sources.hpp"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <numbers>
#include <optional>
#include <span>
#include <string_view>
#include <unordered_map>
#include <utility>

#include "io/snapshot_h5.hpp"

namespace hopper {

SceneError::SceneError(std::string path, std::string why)
    : Failure(FailureKind::InvalidInput, path.empty() ? why : path + ": " + why),
      key_path(std::move(path)),
      reason(std::move(why)) {}

namespace {

using nlohmann::json;
using Keys = std::span<const std::string_view>;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr std::int64_t kInt64Max = std::numeric_limits<std::int64_t>::max();
constexpr std::nullopt_t kRequired = std::nullopt;

// ---------------------------------------------------------------------------------------------
// Messages

[[noreturn]] void fail(const std::string& path, const std::string& reason) {
  throw SceneError(path, reason);
}

std::string join(const std::string& path, std::string_view key) {
  return path.empty() ? std::string(key) : path + "." + std::string(key);
}

std::string join(const std::string& path, std::size_t index) {
  return join(path, std::to_string(index));
}

// The shortest text that reads back as the same double: "0.5", "-1", "1e+30".
std::string format_number(double x) {
  if (std::isnan(x)) return "NaN";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  std::array<char, 32> buf{};
  const auto result = std::to_chars(buf.data(), buf.data() + buf.size(), x);
  return std::string(buf.data(), result.ptr);
}

// The offending value as written, cut short so that a 10^5-particle list does not flood the
// terminal. (nlohmann prints NaN as null, hence the special case.)
std::string describe(const json& v) {
  if (v.is_number_float() && !std::isfinite(v.get<double>())) return format_number(v.get<double>());
  // Invalid UTF-8 in a string (a --set value) is shown replaced, not thrown on.
  std::string text = v.dump(-1, ' ', false, json::error_handler_t::replace);
  constexpr std::size_t kMax = 60;
  if (text.size() > kMax) text = text.substr(0, kMax - 3) + "...";
  return text;
}

[[noreturn]] void fail_type(const std::string& path, std::string_view expected, const json& v) {
  std::string got = v.type_name();
  if (!v.is_null()) got += " " + describe(v);
  fail(path, "expected " + std::string(expected) + ", got " + got);
}

std::string list_text(Keys names) {
  std::string text;
  for (std::string_view n : names) text += (text.empty() ? "" : ", ") + std::string(n);
  return text;
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t substitute = diagonal + (a[i - 1] == b[j - 1] ? 0 : 1);
      diagonal = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, substitute});
    }
  }
  return row[b.size()];
}

// "unknown key (did you mean "friction"?)" for a typo, else the list of keys allowed there.
std::string unknown_key_reason(std::string_view key, Keys known) {
  std::string_view best;
  std::size_t best_distance = 3;  // suggest only within two edits
  for (std::string_view k : known) {
    const std::size_t d = edit_distance(key, k);
    if (d < best_distance && d < key.size()) best = k, best_distance = d;
  }
  if (!best.empty()) return "unknown key (did you mean \"" + std::string(best) + "\"?)";
  return "unknown key; allowed here: " + list_text(known);
}

// ---------------------------------------------------------------------------------------------
// Values

// An interval a number must lie in; the default one accepts every finite number.
struct Range {
  double lo = -kInf;
  double hi = kInf;
  bool lo_open = false;
  bool hi_open = false;

  bool contains(double x) const {
    return (lo_open ? x > lo : x >= lo) && (hi_open ? x < hi : x <= hi);
  }
  bool bounded() const { return std::isfinite(lo) || std::isfinite(hi); }
  // "> 0", ">= 0", "in (-1, 0.5)"
  std::string text() const {
    if (std::isfinite(lo) && std::isfinite(hi)) {
      return std::string("in ") + (lo_open ? "(" : "[") + format_number(lo) + ", " +
             format_number(hi) + (hi_open ? ")" : "]");
    }
    if (std::isfinite(lo)) return (lo_open ? "> " : ">= ") + format_number(lo);
    if (std::isfinite(hi)) return (hi_open ? "< " : "<= ") + format_number(hi);
    return "finite";
  }
};

constexpr Range kAny{};
constexpr Range kPositive{0, kInf, true, false};
constexpr Range kNonNegative{0, kInf, false, false};

double as_number(const json& v, const std::string& path, const Range& range) {
  if (!v.is_number()) fail_type(path, "a number", v);
  const double x = v.get<double>();
  if (!std::isfinite(x)) fail(path, "must be a finite number, got " + format_number(x));
  if (!range.contains(x)) fail(path, "must be " + range.text() + ", got " + describe(v));
  return x;
}

// An integer in [lo, hi]. A float with an integral value (1e5) is accepted too.
std::int64_t as_integer(const json& v, const std::string& path, std::int64_t lo, std::int64_t hi) {
  std::int64_t n = 0;
  if (v.is_number_unsigned()) {
    const auto u = v.get<std::uint64_t>();
    n = u > static_cast<std::uint64_t>(kInt64Max) ? kInt64Max : static_cast<std::int64_t>(u);
  } else if (v.is_number_integer()) {
    n = v.get<std::int64_t>();
  } else if (v.is_number_float()) {
    const double x = v.get<double>();
    if (!std::isfinite(x)) fail(path, "must be a finite number, got " + format_number(x));
    if (x != std::floor(x)) fail(path, "must be an integer, got " + describe(v));
    constexpr double kLimit = 9.2e18;  // within int64; beyond it saturate
    n = x >= kLimit ? kInt64Max : x <= -kLimit ? -kInt64Max : static_cast<std::int64_t>(x);
  } else {
    fail_type(path, "an integer", v);
  }
  if (n < lo || n > hi) {
    const std::string range = hi == kInt64Max
                                  ? ">= " + std::to_string(lo)
                                  : "in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
    fail(path, "must be an integer " + range + ", got " + describe(v));
  }
  return n;
}

bool as_bool(const json& v, const std::string& path) {
  if (!v.is_boolean()) fail_type(path, "true or false", v);
  return v.get<bool>();
}

std::string as_string(const json& v, const std::string& path) {
  if (!v.is_string()) fail_type(path, "a string", v);
  return v.get<std::string>();
}

std::string as_choice(const json& v, const std::string& path, Keys allowed) {
  std::string s = as_string(v, path);
  if (std::find(allowed.begin(), allowed.end(), s) == allowed.end()) {
    fail(path, "must be one of " + list_text(allowed) + ", got " + describe(v));
  }
  return s;
}

Vec3Array as_vec3(const json& v, const std::string& path) {
  if (!v.is_array() || v.size() != 3) fail_type(path, "an array of 3 numbers", v);
  Vec3Array a{};
  for (std::size_t i = 0; i < 3; ++i) a[i] = as_number(v[i], join(path, i), kAny);
  return a;
}

json vec3_json(const Vec3Array& a) { return json::array({a[0], a[1], a[2]}); }

// ---------------------------------------------------------------------------------------------
// Reader: one JSON object of the scene. It refuses keys it does not know, reads each key with
// its type and range checked, and writes the value read, or its default, into the resolved
// output, so that the resolved scene holds every key.

class Reader {
 public:
  Reader(const json& in, json& out, std::string path, Keys keys)
      : in_(in), out_(out), path_(std::move(path)), keys_(keys) {
    if (!in_.is_object()) fail_type(path_.empty() ? "scene" : path_, "an object", in_);
    if (!out_.is_object()) out_ = json::object();
    for (const auto& item : in_.items()) {
      if (!known(item.key())) fail(at(item.key()), unknown_key_reason(item.key(), keys_));
    }
  }

  std::string at(std::string_view key) const { return join(path_, key); }
  const std::string& path() const { return path_; }

  // The value of a key, or nullptr when it is absent or null.
  const json* find(std::string_view key) const {
    if (!known(key)) throw std::logic_error("scene_json: key not declared: " + at(key));
    const auto it = in_.find(std::string(key));
    return it == in_.end() || it->is_null() ? nullptr : &*it;
  }
  bool has(std::string_view key) const { return find(key) != nullptr; }

  std::optional<double> maybe_number(std::string_view key, const Range& range) {
    const json* v = find(key);
    if (!v) return std::nullopt;
    return put(key, as_number(*v, at(key), range));
  }
  double number(std::string_view key, std::optional<double> def, const Range& range) {
    if (std::optional<double> x = maybe_number(key, range)) return *x;
    if (!def) {
      fail(at(key), "required: a number" + (range.bounded() ? " " + range.text() : std::string()));
    }
    return put(key, *def);
  }
  std::int64_t integer(std::string_view key, std::optional<std::int64_t> def, std::int64_t lo,
                       std::int64_t hi) {
    if (const json* v = find(key)) return put(key, as_integer(*v, at(key), lo, hi));
    if (!def) fail(at(key), "required: an integer >= " + std::to_string(lo));
    return put(key, *def);
  }
  bool boolean(std::string_view key, bool def) {
    const json* v = find(key);
    return put(key, v ? as_bool(*v, at(key)) : def);
  }
  std::string string(std::string_view key, std::optional<std::string> def) {
    if (const json* v = find(key)) return put(key, as_string(*v, at(key)));
    if (!def) fail(at(key), "required: a string");
    return put(key, *def);
  }
  std::string choice(std::string_view key, Keys allowed, std::optional<std::string> def) {
    if (const json* v = find(key)) return put(key, as_choice(*v, at(key), allowed));
    if (!def) fail(at(key), "required: one of " + list_text(allowed));
    return put(key, *def);
  }
  Vec3Array vec3(std::string_view key, std::optional<Vec3Array> def) {
    const json* v = find(key);
    if (!v && !def) fail(at(key), "required: an array of 3 numbers");
    const Vec3Array a = v ? as_vec3(*v, at(key)) : *def;
    out_[std::string(key)] = vec3_json(a);
    return a;
  }
  // An array of numbers in range; absent = [].
  std::vector<double> numbers(std::string_view key, const Range& range) {
    std::vector<double> xs;
    if (const json* v = array(key)) {
      for (std::size_t i = 0; i < v->size(); ++i) {
        xs.push_back(as_number((*v)[i], join(at(key), i), range));
      }
    }
    out_[std::string(key)] = xs;
    return xs;
  }
  // A list of distinct names out of `allowed`; absent = def.
  std::vector<std::string> subset(std::string_view key, Keys allowed,
                                  std::vector<std::string> def) {
    const json* v = array(key);
    if (!v) return put(key, std::move(def));
    std::vector<std::string> names;
    for (std::size_t i = 0; i < v->size(); ++i) {
      std::string name = as_choice((*v)[i], join(at(key), i), allowed);
      if (std::find(names.begin(), names.end(), name) != names.end()) {
        fail(join(at(key), i), "\"" + name + "\" is listed twice");
      }
      names.push_back(std::move(name));
    }
    return put(key, std::move(names));
  }

  // An array-valued key, or nullptr when absent. Its output slot becomes an array of as many
  // nulls, for the caller to fill element by element (see out_slot).
  const json* array(std::string_view key) {
    const json* v = find(key);
    if (!v) return nullptr;
    if (!v->is_array()) fail_type(at(key), "an array", *v);
    out_[std::string(key)] = json(json::array_t(v->size()));
    return v;
  }
  json& out_slot(std::string_view key) { return out_[std::string(key)]; }

  // A nested object; absent = {} (all its defaults).
  Reader object(std::string_view key, Keys keys) {
    static const json kEmpty = json::object();
    const json* v = find(key);
    return Reader(v ? *v : kEmpty, out_[std::string(key)], at(key), keys);
  }

 private:
  bool known(std::string_view key) const {
    return std::find(keys_.begin(), keys_.end(), key) != keys_.end();
  }
  template <class T>
  T put(std::string_view key, T value) {
    out_[std::string(key)] = value;
    return value;
  }

  const json& in_;
  json& out_;
  std::string path_;
  Keys keys_;
};

// ---------------------------------------------------------------------------------------------
// Key tables

constexpr std::string_view kSceneKeys[] = {"name",      "seed",    "time_step", "gravity",
                                           "material",  "hopper",  "walls",     "particles",
                                           "removal_z", "stages",  "output",    "averaging",
                                           "render",    "effects", "preset",    "description"};
constexpr std::string_view kMaterialKeys[] = {
    "normal_model",     "density",           "youngs_modulus", "poisson_ratio",     "friction",
    "rolling_friction", "rolling_stiffness", "normal_damping", "tangential_damping",
    "normal_stiffness"};
constexpr std::string_view kHopperKeys[] = {"diameter", "orifice_diameter", "height",
                                            "wall_friction"};
constexpr std::string_view kWallTypes[] = {"plane", "cylinder", "bottom"};
constexpr std::string_view kPlaneKeys[] = {"type", "friction", "point", "normal"};
constexpr std::string_view kCylinderKeys[] = {"type", "friction", "radius", "z_min", "z_max"};
constexpr std::string_view kBottomKeys[] = {"type", "friction", "z", "orifice_radius"};
constexpr std::string_view kParticlesKeys[] = {"fill", "list", "file", "snapshot"};
constexpr std::string_view kFillKeys[] = {"count", "diameter_min", "diameter_max", "initial_speed",
                                          "volume_fraction"};
constexpr std::string_view kListEntryKeys[] = {"position", "diameter", "velocity",
                                               "angular_velocity"};
constexpr std::string_view kStageKeys[] = {"name", "open_orifice", "duration", "until",
                                           "max_duration", "min_duration"};
constexpr std::string_view kUntilKeys[] = {"kinetic_energy_below"};
constexpr std::string_view kOutputKeys[] = {"snapshot_interval", "contacts", "series_interval",
                                            "checkpoint_interval"};
constexpr std::string_view kAveragingKeys[] = {
    "kernel", "spatial_width", "temporal_width",     "sample_interval", "grid", "azimuthal_samples",
    "times",  "every",         "fields",           "symmetric_two_point"};
constexpr std::string_view kGridKeys[] = {"r_max", "z_min", "z_max", "spacing"};
constexpr std::string_view kRenderKeys[] = {"times", "images", "width", "height", "color_by"};
constexpr std::string_view kEffectKeys[] = {
    "friction", "normal_damping", "tangential_damping", "rolling_friction", "gravity", "walls"};

// ---------------------------------------------------------------------------------------------
// Sections

MaterialDef read_material(Reader r) {
  MaterialDef m;
  const std::string model = r.choice("normal_model", kNormalModelNames,
                                     std::string(kNormalModelNames[static_cast<int>(m.normal_model)]));
  for (std::size_t k = 0; k < kNormalModelNames.size(); ++k) {
    if (kNormalModelNames[k] == model) m.normal_model = static_cast<NormalModel>(k);
  }
  m.density = r.number("density", m.density, kPositive);
  m.youngs_modulus = r.number("youngs_modulus", m.youngs_modulus, kPositive);
  m.poisson_ratio = r.number("poisson_ratio", m.poisson_ratio, Range{-1, 0.5, true, true});
  m.friction = r.number("friction", m.friction, kNonNegative);
  m.rolling_friction = r.number("rolling_friction", m.rolling_friction, kNonNegative);
  m.rolling_stiffness = r.number("rolling_stiffness", m.rolling_stiffness, kNonNegative);
  m.normal_damping = r.number("normal_damping", m.normal_damping, kNonNegative);
  m.tangential_damping = r.number("tangential_damping", m.tangential_damping, kNonNegative);
  if (m.normal_model == NormalModel::Hooke) {
    m.normal_stiffness =
        r.number("normal_stiffness", HookeNormal::default_stiffness(m), kPositive);
  } else if (r.has("normal_stiffness")) {
    fail(r.at("normal_stiffness"), "only applies with normal_model \"hooke\" (a linear spring)");
  }
  return m;
}

// The hopper as given; its height may still be missing (it can default from the particles).
struct HopperInput {
  HopperDef def;
  bool height_given = false;
};

std::optional<HopperInput> read_hopper(Reader& scene) {
  if (!scene.has("hopper")) return std::nullopt;
  Reader r = scene.object("hopper", kHopperKeys);
  HopperInput h;
  h.def.diameter = r.number("diameter", kRequired, kPositive);
  h.def.orifice_diameter =
      r.number("orifice_diameter", h.def.orifice_diameter, Range{0, h.def.diameter, false, true});
  if (std::optional<double> height = r.maybe_number("height", kPositive)) {
    h.def.height = *height;
    h.height_given = true;
  }
  h.def.wall_friction = r.number("wall_friction", h.def.wall_friction, kNonNegative);
  return h;
}

// Refuses a fill the machine cannot hold: about 2 KiB per particle for its state, neighbours and
// contact history, against the physical memory; and more than 2^31 particles, past which an
// index no longer fits in 32 bits.
void check_fill_count(std::int64_t count, const std::string& path, const json& written) {
  constexpr std::int64_t kIndexLimit = std::int64_t{1} << 31;
  constexpr std::int64_t kBytesPerParticle = 2048;
  if (count > kIndexLimit) {
    fail(path,
         "at most " + std::to_string(kIndexLimit) + " particles (2^31), got " + describe(written));
  }
  const long pages = sysconf(_SC_PHYS_PAGES);
  const long page_size = sysconf(_SC_PAGE_SIZE);
  if (pages <= 0 || page_size <= 0) return;  // unknown memory: only the index limit applies
  const std::int64_t memory = static_cast<std::int64_t>(pages) * page_size;
  const std::int64_t limit = memory / kBytesPerParticle;
  if (count > limit) {
    const double gib = static_cast<double>(memory) / (1 << 30);
    fail(path, "at most " + std::to_string(limit) + " particles fit in this machine's " +
                   format_number(std::round(gib * 10) / 10) + " GiB of memory (" +
                   std::to_string(kBytesPerParticle) + " bytes each), got " + describe(written));
  }
}

FillDef read_fill(Reader r, const std::optional<HopperInput>& hopper) {
  FillDef f;
  f.count = r.integer("count", kRequired, 1, kInt64Max);
  check_fill_count(f.count, r.at("count"), *r.find("count"));
  f.diameter_min = r.number("diameter_min", f.diameter_min, kPositive);
  f.diameter_max = r.number("diameter_max", f.diameter_max, kPositive);
  if (f.diameter_min > f.diameter_max) {
    fail(r.at("diameter_min"), "must be <= diameter_max (" + format_number(f.diameter_max) +
                                   "), got " + format_number(f.diameter_min));
  }
  f.initial_speed = r.number("initial_speed", f.initial_speed, kNonNegative);
  f.volume_fraction = r.number("volume_fraction", f.volume_fraction, Range{0, 0.5, true, false});
  if (!hopper) {
    fail(r.path(),
         "fills a hopper, and the scene has none: give hopper.diameter (and "
         "orifice_diameter), or give particles.list or particles.file instead");
  }
  if (f.diameter_max >= hopper->def.diameter) {
    fail(r.at("diameter_max"), "must be smaller than hopper.diameter (" +
                                   format_number(hopper->def.diameter) + "), got " +
                                   format_number(f.diameter_max));
  }
  return f;
}

ParticleInit read_list_entry(const json& in, json& out, const std::string& path) {
  Reader r(in, out, path, kListEntryKeys);
  ParticleInit p;
  p.position = r.vec3("position", kRequired);
  p.diameter = r.number("diameter", kRequired, kPositive);
  p.velocity = r.vec3("velocity", p.velocity);
  p.angular_velocity = r.vec3("angular_velocity", p.angular_velocity);
  return p;
}

std::vector<ParticleInit> read_list(Reader& r) {
  const json& items = *r.array("list");
  if (items.empty()) fail(r.at("list"), "must hold at least one particle");
  json& out = r.out_slot("list");
  std::vector<ParticleInit> list;
  list.reserve(items.size());
  for (std::size_t i = 0; i < items.size(); ++i) {
    list.push_back(read_list_entry(items[i], out[i], join(r.at("list"), i)));
  }
  return list;
}

// Particles read from a file, checked as a list would be.
void check_file_particles(const std::vector<ParticleInit>& list, const std::string& path,
                          const std::string& file) {
  if (list.empty()) fail(path, file + ": holds no particles");
  for (std::size_t i = 0; i < list.size(); ++i) {
    const ParticleInit& p = list[i];
    const bool finite = std::all_of(p.position.begin(), p.position.end(),
                                    [](double x) { return std::isfinite(x); });
    if (!finite)
      fail(path, file + ": particle " + std::to_string(i) + " has a non-finite position");
    if (!(std::isfinite(p.diameter) && p.diameter > 0)) {
      fail(path, file + ": particle " + std::to_string(i) + " has diameter " +
                     format_number(p.diameter) + "; it must be > 0");
    }
  }
  // Ids (a snapshot's): all given or none, each once, and small enough for the tables indexed
  // by id (sim/neighbor_list.cpp keeps one entry per id up to the largest).
  const bool any_id = std::any_of(list.begin(), list.end(), [](const ParticleInit& p) { return p.id >= 0; });
  if (!any_id) return;
  constexpr std::int64_t kMaxId = 50'000'000;
  std::vector<std::int64_t> ids;
  ids.reserve(list.size());
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::int64_t id = list[i].id;
    if (id < 0 || id >= kMaxId) {
      fail(path, file + ": particle " + std::to_string(i) + " has id " + std::to_string(id) +
                     "; ids must be in [0, " + std::to_string(kMaxId) + ")");
    }
    ids.push_back(id);
  }
  std::sort(ids.begin(), ids.end());
  const auto twice = std::adjacent_find(ids.begin(), ids.end());
  if (twice != ids.end()) {
    fail(path, file + ": id " + std::to_string(*twice) + " is held by two particles");
  }
}

std::vector<ParticleInit> read_file_source(Reader& r, const std::string& base_dir,
                                           ParticleSource& source, bool read_file) {
  namespace fs = std::filesystem;
  fs::path file = r.string("file", kRequired);
  if (file.is_relative() && !base_dir.empty()) file = fs::path(base_dir) / file;
  file = fs::absolute(file).lexically_normal();
  source.file = file.string();
  r.out_slot("file") = source.file;

  const bool h5 = file.extension() == ".h5";
  if (!h5 && r.has("snapshot")) {
    fail(r.at("snapshot"), "only applies to an .h5 snapshot file; " + source.file +
                               " is read as a text file of x y z diameter");
  }
  if (h5) source.snapshot = r.string("snapshot", "last");
  if (!read_file) return {};

  std::vector<ParticleInit> list;
  try {
    list = h5 ? read_particles_from_snapshot(source.file, source.snapshot)
              : read_particle_text_file(source.file);
  } catch (const SceneError&) {
    throw;
  } catch (const std::exception& e) {
    fail(r.at("file"), e.what());
  }
  check_file_particles(list, r.at("file"), source.file);
  return list;
}

// Refuses two particles whose centres are closer than 1e-9: a hash grid with cells of half the
// smallest diameter, so a sensible packing has about one particle per cell.
void check_distinct_centres(const std::vector<ParticleInit>& list, const std::string& path) {
  constexpr double kTolerance = 1e-9;
  double dmin = kInf;
  for (const ParticleInit& p : list) dmin = std::min(dmin, p.diameter);
  const double cell = std::max(dmin / 2, kTolerance);

  using Cell = std::array<std::int64_t, 3>;
  struct CellHash {
    std::size_t operator()(const Cell& c) const {
      const auto h = static_cast<std::uint64_t>(c[0]) * 73856093u ^
                     static_cast<std::uint64_t>(c[1]) * 19349663u ^
                     static_cast<std::uint64_t>(c[2]) * 83492791u;
      return static_cast<std::size_t>(h);
    }
  };
  const auto cell_of = [cell](const Vec3Array& x) {
    constexpr double kClamp = 4e18;  // far cells merge: still correct, only slower
    Cell c{};
    for (std::size_t k = 0; k < 3; ++k) {
      c[k] = static_cast<std::int64_t>(std::clamp(std::floor(x[k] / cell), -kClamp, kClamp));
    }
    return c;
  };

  std::unordered_map<Cell, std::vector<std::size_t>, CellHash> grid;
  grid.reserve(list.size());
  for (std::size_t i = 0; i < list.size(); ++i) {
    const Vec3Array& xi = list[i].position;
    const Cell ci = cell_of(xi);
    for (std::int64_t dx = -1; dx <= 1; ++dx) {
      for (std::int64_t dy = -1; dy <= 1; ++dy) {
        for (std::int64_t dz = -1; dz <= 1; ++dz) {
          const auto it = grid.find(Cell{ci[0] + dx, ci[1] + dy, ci[2] + dz});
          if (it == grid.end()) continue;
          for (std::size_t j : it->second) {
            const Vec3Array& xj = list[j].position;
            const double d2 = (xi[0] - xj[0]) * (xi[0] - xj[0]) +
                              (xi[1] - xj[1]) * (xi[1] - xj[1]) + (xi[2] - xj[2]) * (xi[2] - xj[2]);
            if (d2 < kTolerance * kTolerance) {
              fail(path, "particles " + std::to_string(j) + " and " + std::to_string(i) +
                             " have the same centre");
            }
          }
        }
      }
    }
    grid[ci].push_back(i);
  }
}

ParticleSource read_particles(Reader& scene, const std::optional<HopperInput>& hopper,
                              const std::string& base_dir, bool read_files) {
  Reader r = scene.object("particles", kParticlesKeys);
  const int sources = int{r.has("fill")} + int{r.has("list")} + int{r.has("file")};
  if (sources != 1) fail(r.path(), "give exactly one of fill, list, file");
  if (r.has("snapshot") && !r.has("file")) {
    fail(r.at("snapshot"), "only applies with particles.file (an .h5 snapshot file)");
  }

  ParticleSource source;
  if (r.has("fill")) {
    source.kind = SourceKind::Fill;
    source.fill = read_fill(r.object("fill", kFillKeys), hopper);
    return source;
  }
  if (r.has("list")) {
    source.kind = SourceKind::List;
    source.list = read_list(r);
    check_distinct_centres(source.list, r.at("list"));
    return source;
  }
  source.kind = SourceKind::File;
  source.list = read_file_source(r, base_dir, source, read_files);
  if (read_files) check_distinct_centres(source.list, r.at("file"));
  return source;
}

// hopper.height when absent: room for the fill plus 5, or 5 above the highest given particle.
void default_hopper_height(HopperInput& hopper, const ParticleSource& particles, json& out) {
  if (hopper.height_given) return;
  double height = 0;
  std::string why;
  if (particles.kind == SourceKind::Fill) {
    height = fill_height(particles.fill, hopper.def.diameter) + 5;
    why = "the fill's height + 5";
  } else {
    double z_max = -kInf;
    for (const ParticleInit& p : particles.list) z_max = std::max(z_max, p.position[2]);
    height = z_max + 5;
    why = "the highest particle centre + 5";
  }
  if (!(height > 0)) {
    fail("hopper.height", "its default (" + why + " = " + format_number(height) +
                              ") is not > 0; give hopper.height");
  }
  hopper.def.height = height;
  out["height"] = height;
}

// The hopper shorthand: its cylinder, then its bottom (SPEC.md, "hopper").
std::vector<WallDef> hopper_walls(const HopperDef& h) {
  WallDef cylinder;
  cylinder.type = WallType::Cylinder;
  cylinder.radius = h.diameter / 2;
  cylinder.z_min = 0;
  cylinder.z_max = h.height;
  cylinder.friction = h.wall_friction;
  WallDef bottom;
  bottom.type = WallType::Bottom;
  bottom.z = 0;
  bottom.orifice_radius = h.orifice_diameter / 2;
  bottom.friction = h.wall_friction;
  return {cylinder, bottom};
}

// The unit normal; a normal that is already unit length (a resolved scene) is kept bit for bit.
Vec3Array unit_normal(const Vec3Array& n, const std::string& path) {
  const double norm = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  if (norm == 0) fail(path, "must not be the zero vector");
  if (std::abs(norm - 1) <= 4 * std::numeric_limits<double>::epsilon()) return n;
  return {n[0] / norm, n[1] / norm, n[2] / norm};
}

WallDef read_wall(const json& in, json& out, const std::string& path) {
  if (!in.is_object()) fail_type(path, "an object", in);
  const auto type_it = in.find("type");
  if (type_it == in.end() || type_it->is_null()) {
    fail(join(path, "type"), "required: one of " + list_text(kWallTypes));
  }
  const std::string type = as_choice(*type_it, join(path, "type"), kWallTypes);
  const Keys keys = type == "plane"      ? Keys(kPlaneKeys)
                    : type == "cylinder" ? Keys(kCylinderKeys)
                                         : Keys(kBottomKeys);
  Reader r(in, out, path, keys);
  r.choice("type", kWallTypes, kRequired);
  WallDef w;
  w.friction = r.number("friction", w.friction, kNonNegative);
  if (type == "plane") {
    w.type = WallType::Plane;
    w.point = r.vec3("point", w.point);
    w.normal = unit_normal(r.vec3("normal", w.normal), r.at("normal"));
    r.out_slot("normal") = vec3_json(w.normal);
  } else if (type == "cylinder") {
    w.type = WallType::Cylinder;
    w.radius = r.number("radius", kRequired, kPositive);
    w.z_min = r.number("z_min", w.z_min, kAny);
    w.z_max = r.number("z_max", kRequired, kAny);
    if (!(w.z_max > w.z_min)) {
      fail(r.at("z_max"),
           "must be > z_min (" + format_number(w.z_min) + "), got " + format_number(w.z_max));
    }
  } else {
    w.type = WallType::Bottom;
    w.z = r.number("z", w.z, kAny);
    w.orifice_radius = r.number("orifice_radius", w.orifice_radius, kNonNegative);
  }
  return w;
}

std::vector<WallDef> read_walls(Reader& scene, const std::optional<HopperDef>& hopper) {
  std::vector<WallDef> walls;
  if (hopper) walls = hopper_walls(*hopper);
  scene.out_slot("walls") = json::array();  // the explicit walls only; the hopper stays shorthand
  if (const json* items = scene.array("walls")) {
    json& out = scene.out_slot("walls");
    for (std::size_t i = 0; i < items->size(); ++i) {
      walls.push_back(read_wall((*items)[i], out[i], join(scene.at("walls"), i)));
    }
  }
  return walls;
}

StageDef read_stage(const json& in, json& out, const std::string& path, std::size_t index) {
  Reader r(in, out, path, kStageKeys);
  StageDef s;
  s.name = r.string("name", "stage" + std::to_string(index));
  s.open_orifice = r.boolean("open_orifice", s.open_orifice);
  s.duration = r.maybe_number("duration", kPositive);
  if (r.has("until")) {
    s.kinetic_energy_below =
        r.object("until", kUntilKeys).number("kinetic_energy_below", kRequired, kPositive);
  }
  s.max_duration = r.maybe_number("max_duration", kPositive);

  if (!s.duration && !s.kinetic_energy_below) {
    fail(path, "give duration, or until with max_duration");
  }
  if (s.duration && s.kinetic_energy_below) {
    fail(path, "give duration or until, not both");
  }
  if (s.kinetic_energy_below && !s.max_duration) {
    fail(r.at("max_duration"), "required with until: the longest the stage may run");
  }
  if (s.duration && s.max_duration) {
    fail(r.at("max_duration"),
         "only applies with until; a stage with a duration runs exactly that");
  }
  if (s.kinetic_energy_below) {
    s.min_duration = r.number("min_duration", 0.0, kNonNegative);
    if (*s.min_duration >= *s.max_duration) {
      fail(r.at("min_duration"), "must be below max_duration (" +
                                     std::to_string(*s.max_duration) + "), got " +
                                     std::to_string(*s.min_duration));
    }
  } else if (r.has("min_duration")) {
    fail(r.at("min_duration"), "only applies with until: the time before the condition is checked");
  }
  return s;
}

std::vector<StageDef> read_stages(Reader& scene) {
  const json* items = scene.array("stages");
  if (!items || items->empty()) {
    fail(scene.at("stages"), "required: a non-empty array of stages, e.g. [{\"duration\": 10}]");
  }
  json& out = scene.out_slot("stages");
  std::vector<StageDef> stages;
  for (std::size_t i = 0; i < items->size(); ++i) {
    stages.push_back(read_stage((*items)[i], out[i], join(scene.at("stages"), i), i));
  }
  return stages;
}

OutputDef read_output(Reader r) {
  OutputDef o;
  o.snapshot_interval = r.number("snapshot_interval", o.snapshot_interval, kNonNegative);
  o.contacts = r.boolean("contacts", o.contacts);
  o.series_interval = r.number("series_interval", o.series_interval, kPositive);
  o.checkpoint_interval = r.number(
      "checkpoint_interval", o.snapshot_interval > 0 ? o.snapshot_interval : o.checkpoint_interval,
      kPositive);
  return o;
}

// A list of times: sorted, without duplicates (the resolved JSON keeps them as given).
std::vector<double> sorted_times(std::vector<double> times) {
  std::sort(times.begin(), times.end());
  times.erase(std::unique(times.begin(), times.end()), times.end());
  return times;
}

// Defaults from scene/averaging.hpp; with a hopper the grid spans its radius and height.
AveragingSettings read_averaging(Reader r, const std::optional<HopperDef>& hopper,
                                 double time_step) {
  AveragingSettings a;
  a.kernel = kernel_from_name(r.choice("kernel", kKernelNames, kernel_name(a.kernel)));
  a.spatial_width = r.number("spatial_width", a.spatial_width, kPositive);
  a.temporal_width = r.number("temporal_width", a.temporal_width, kNonNegative);
  a.sample_interval = r.number("sample_interval", a.sample_interval, kPositive);
  {
    Reader grid = r.object("grid", kGridKeys);
    FieldGrid& g = a.grid;
    g.r_max = grid.number("r_max", hopper ? hopper->diameter / 2 : g.r_max, kPositive);
    g.z_min = grid.number("z_min", g.z_min, kAny);
    // Without a hopper: as high above z_min as the default grid is above its own.
    const double default_height = FieldGrid{}.z_max - FieldGrid{}.z_min;
    g.z_max = grid.number("z_max", hopper ? hopper->height : g.z_min + default_height, kAny);
    if (!(g.z_max > g.z_min)) {
      fail(grid.at("z_max"),
           "must be > z_min (" + format_number(g.z_min) + "), got " + format_number(g.z_max));
    }
    g.spacing = grid.number("spacing", g.spacing, kPositive);
  }
  a.azimuthal_samples = static_cast<int>(
      r.integer("azimuthal_samples", a.azimuthal_samples, 0, kMaxAzimuthalSamples));
  a.times = sorted_times(r.numbers("times", kNonNegative));
  if (const std::optional<double> every = r.maybe_number("every", kPositive)) {
    // A frame per step or closer is the same sample again (and a frame costs far more than a
    // step): refused rather than computed.
    if (*every < time_step * (1 - 1e-9)) {
      fail(r.at("every"), "must be at least the time step (" + format_number(time_step) +
                              "), got " + format_number(*every));
    }
    a.every = *every;
  }
  std::vector<std::string> all(kFieldNames.begin(), kFieldNames.end());
  const std::vector<std::string> fields = r.subset("fields", kFieldNames, all);
  for (std::size_t k = 0; k < kFieldNames.size(); ++k) {
    a.fields.*kFieldFlags[k] =
        std::find(fields.begin(), fields.end(), kFieldNames[k]) != fields.end();
  }
  a.symmetric_two_point = r.boolean("symmetric_two_point", a.symmetric_two_point);
  return a;
}

RenderDef read_render(Reader r) {
  constexpr std::int64_t kMinPixels = 16;
  constexpr std::int64_t kMaxPixels = 8192;
  RenderDef d;
  d.times = sorted_times(r.numbers("times", kNonNegative));
  const std::vector<std::string> images = r.subset("images", kImageKinds, {});
  for (std::string_view k : kImageKinds) {
    if (std::find(images.begin(), images.end(), k) != images.end()) d.images.emplace_back(k);
  }
  d.width = static_cast<int>(r.integer("width", d.width, kMinPixels, kMaxPixels));
  d.height = static_cast<int>(r.integer("height", d.height, kMinPixels, kMaxPixels));
  // Checked when an image is drawn (a failed image is logged in status.json; the run goes on).
  d.color_by = r.string("color_by", d.color_by);
  return d;
}

// An effect is simulated iff the scene calls for it and its override (default true) allows it.
EffectsDef resolve_effects(Reader r, const Scene& s) {
  EffectsDef allowed;
  allowed.friction = r.boolean("friction", true);
  allowed.normal_damping = r.boolean("normal_damping", true);
  allowed.tangential_damping = r.boolean("tangential_damping", true);
  allowed.rolling_friction = r.boolean("rolling_friction", true);
  allowed.gravity = r.boolean("gravity", true);
  allowed.walls = r.boolean("walls", true);

  const MaterialDef& m = s.material;
  const bool wall_friction =
      std::any_of(s.walls.begin(), s.walls.end(), [](const WallDef& w) { return w.friction > 0; });
  EffectsDef e;
  e.friction = allowed.friction && (m.friction > 0 || wall_friction);
  e.normal_damping = allowed.normal_damping && m.normal_damping > 0;
  e.tangential_damping = allowed.tangential_damping && m.tangential_damping > 0 && e.friction;
  e.rolling_friction = allowed.rolling_friction && m.rolling_friction > 0;
  e.gravity = allowed.gravity && (s.gravity[0] != 0 || s.gravity[1] != 0 || s.gravity[2] != 0);
  e.walls = allowed.walls && !s.walls.empty();
  return e;
}

json effects_json(const EffectsDef& e) {
  return {{"friction", e.friction},
          {"normal_damping", e.normal_damping},
          {"tangential_damping", e.tangential_damping},
          {"rolling_friction", e.rolling_friction},
          {"gravity", e.gravity},
          {"walls", e.walls}};
}

// ---------------------------------------------------------------------------------------------
// Files and --set

std::string read_text_file(const std::string& path, const std::string& what) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) fail("", path + ": is a directory, not a " + what);
  std::ifstream in(path, std::ios::binary);
  if (!in) fail("", path + ": cannot open " + what + ": " + std::strerror(errno));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) fail("", path + ": cannot read " + what);
  return text;
}

json parse_json_file(const std::string& path) {
  const std::string text = read_text_file(path, "scene file");
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    // e.what() is "[json.exception.parse_error.101] parse error at line 3, column 5: ...".
    std::string detail = e.what();
    if (const auto close = detail.find("] ");
        detail.rfind("[json", 0) == 0 && close != std::string::npos) {
      detail = detail.substr(close + 2);
    }
    fail("", path + ": invalid JSON: " + detail);
  } catch (const json::out_of_range& e) {
    fail("", path + ": invalid JSON: a number beyond the range of a double (" +
                 std::string(e.what()) + ")");
  }
}

std::optional<std::size_t> parse_index(std::string_view step) {
  std::size_t index = 0;
  const auto result = std::from_chars(step.data(), step.data() + step.size(), index);
  if (step.empty() || result.ec != std::errc() || result.ptr != step.data() + step.size()) {
    return std::nullopt;
  }
  return index;
}

// "no entries", "1 entry, index 0", "3 entries, indices 0 to 2"
std::string entries_text(std::size_t n) {
  if (n == 0) return "no entries";
  if (n == 1) return "1 entry, index 0";
  return std::to_string(n) + " entries, indices 0 to " + std::to_string(n - 1);
}

std::vector<std::string> split_key_path(const std::string& path) {
  std::vector<std::string> steps;
  std::size_t start = 0;
  while (true) {
    const std::size_t dot = path.find('.', start);
    steps.push_back(path.substr(start, dot - start));
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  for (const std::string& step : steps) {
    if (step.empty()) fail(path, "a key path needs a key between every two dots");
  }
  return steps;
}



// One field of a text particle file as a number; nullopt if it is not one.
std::optional<double> parse_field(std::string_view field) {
  if (field.size() > 1 && field[0] == '+') field.remove_prefix(1);
  double x = 0;
  const auto result = std::from_chars(field.data(), field.data() + field.size(), x);
  if (result.ec != std::errc() || result.ptr != field.data() + field.size()) return std::nullopt;
  return x;
}

// The fields of a line, '#' comments removed, split at runs of whitespace and commas.
std::vector<std::string_view> split_fields(std::string_view line) {
  line = line.substr(0, line.find('#'));
  constexpr std::string_view kSeparators = " \t\r\v\f,";
  std::vector<std::string_view> fields;
  std::size_t start = line.find_first_not_of(kSeparators);
  while (start != std::string_view::npos) {
    const std::size_t end = line.find_first_of(kSeparators, start);
    fields.push_back(line.substr(start, end - start));
    start = line.find_first_not_of(kSeparators, end);
  }
  return fields;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

LoadedScene parse_scene(const nlohmann::json& j, const std::string& base_dir,
                        const ParseOptions& options) {
  LoadedScene loaded;
  Scene& s = loaded.scene;
  Reader scene(j, loaded.resolved, "", kSceneKeys);

  s.name = scene.string("name", s.name);
  s.preset = scene.string("preset", s.preset);
  s.description = scene.string("description", s.description);
  s.seed = static_cast<std::uint64_t>(
      scene.integer("seed", static_cast<std::int64_t>(s.seed), 0, kInt64Max));
  s.time_step = scene.number("time_step", s.time_step, kPositive);
  s.gravity = scene.vec3("gravity", s.gravity);
  s.removal_z = scene.number("removal_z", s.removal_z, kAny);
  s.material = read_material(scene.object("material", kMaterialKeys));

  std::optional<HopperInput> hopper = read_hopper(scene);
  s.particles = read_particles(scene, hopper, base_dir, options.read_particle_files);
  if (hopper) {
    default_hopper_height(*hopper, s.particles, scene.out_slot("hopper"));
    s.hopper = hopper->def;
  }
  s.walls = read_walls(scene, s.hopper);
  s.stages = read_stages(scene);
  s.output = read_output(scene.object("output", kOutputKeys));
  s.averaging =
      read_averaging(scene.object("averaging", kAveragingKeys), s.hopper, s.time_step);
  s.render = read_render(scene.object("render", kRenderKeys));
  s.effects = resolve_effects(scene.object("effects", kEffectKeys), s);
  loaded.resolved["effects"] = effects_json(s.effects);
  return loaded;
}

LoadedScene load_scene_file(const std::string& path, const std::vector<std::string>& sets) {
  json j = parse_json_file(path);
  for (const std::string& assignment : sets) apply_set(j, assignment);
  return parse_scene(j, std::filesystem::path(path).parent_path().string());
}

Scene read_run_scene(const std::string& run_dir) {
  const std::string path = (std::filesystem::path(run_dir) / "scene.json").string();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    fail("", run_dir + ": not a run directory (no scene.json)");
  }
  ParseOptions options;
  options.read_particle_files = false;
  return parse_scene(parse_json_file(path), run_dir, options).scene;
}

json parse_set_value(const std::string& text) {
  try {
    return json::parse(text);
  } catch (const json::parse_error&) {
    return text;  // `name=x`: not JSON, so the string itself
  } catch (const json::out_of_range&) {
    // Found by fuzz/fuzz_scene: 1e999 escaped as a json::out_of_range.
    fail(text, "a number beyond the range of a double");
  }
}

void apply_set(nlohmann::json& j, const std::string& assignment) {
  // A scene is JSON text, which is UTF-8: an assignment that is not would make a scene that
  // cannot be written (scene.json) or shown in a message.
  try {
    (void)json(assignment).dump();
  } catch (const json::type_error&) {
    fail(json(assignment).dump(-1, ' ', false, json::error_handler_t::replace),
         "not valid UTF-8 text (a scene's keys and values are JSON text)");
  }
  const std::size_t eq = assignment.find('=');
  if (eq == std::string::npos) {
    fail(assignment, "expected KEY.PATH=VALUE, e.g. time_step=0.0005 or stages.1.duration=30");
  }
  const std::string path = assignment.substr(0, eq);
  const std::vector<std::string> steps = split_key_path(path);
  json value = parse_set_value(assignment.substr(eq + 1));

  // Walk what exists without changing anything; only a valid path is then written.
  json* node = &j;
  std::string walked;
  std::size_t k = 0;
  for (; k < steps.size(); ++k) {
    const std::string& step = steps[k];
    const std::string here = join(walked, step);
    if (node->is_array()) {
      const std::optional<std::size_t> index = parse_index(step);
      if (!index) {
        fail(here, (walked.empty() ? "the scene" : walked) + " is an array: the step after it " +
                       "must be an index, got \"" + step + "\"");
      }
      if (*index >= node->size()) {
        fail(here, "index out of range: " + walked + " has " + entries_text(node->size()));
      }
      node = &(*node)[*index];
    } else if (node->is_object()) {
      const auto it = node->find(step);
      if (it == node->end()) break;  // from here on the keys are created
      node = &*it;
    } else if (node->is_null()) {
      if (parse_index(step)) {
        fail(here, (walked.empty() ? "the scene" : walked) +
                       " is null, so it cannot be indexed; set the whole array instead");
      }
      break;
    } else {
      fail(here, (walked.empty() ? "the scene" : walked) + " is a " + node->type_name() +
                     ", not an object, so it has no key \"" + step + "\"");
    }
    walked = here;
  }
  // Keys still to create: objects only. An array cannot be created one index at a time.
  for (std::size_t m = k + 1; m < steps.size(); ++m) {
    if (parse_index(steps[m])) {
      std::string missing = walked;
      for (std::size_t n = k; n < m; ++n) missing = join(missing, steps[n]);
      fail(join(missing, steps[m]), missing +
                                        " does not exist, so it cannot be indexed; set the "
                                        "whole array, e.g. " +
                                        missing + "=[...]");
    }
  }
  for (; k < steps.size(); ++k) node = &(*node)[steps[k]];
  *node = std::move(value);
}

std::vector<ParticleInit> read_particle_text_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open: " + std::strerror(errno));
  std::vector<ParticleInit> particles;
  bool header_allowed = true;
  std::string line;
  for (std::size_t line_no = 1; std::getline(in, line); ++line_no) {
    const std::vector<std::string_view> fields = split_fields(line);
    if (fields.empty()) continue;
    const std::string where = path + ":" + std::to_string(line_no) + ": ";
    const bool may_be_header = header_allowed;
    header_allowed = false;

    std::vector<double> values;
    for (std::size_t c = 0; c < fields.size(); ++c) {
      const std::optional<double> x = parse_field(fields[c]);
      if (x) {
        values.push_back(*x);
        continue;
      }
      if (may_be_header) break;
      throw std::runtime_error(where + "column " + std::to_string(c + 1) + " \"" +
                               std::string(fields[c]) +
                               "\" is not a number (expected x y z diameter)");
    }
    if (values.size() < fields.size()) continue;  // the header line
    if (values.size() != 4) {
      throw std::runtime_error(where + "expected 4 columns x y z diameter, got " +
                               std::to_string(values.size()));
    }
    if (!std::all_of(values.begin(), values.end(), [](double x) { return std::isfinite(x); })) {
      throw std::runtime_error(where + "every column must be a finite number");
    }
    if (!(values[3] > 0)) {
      throw std::runtime_error(where + "diameter must be > 0, got " + format_number(values[3]));
    }
    ParticleInit p;
    p.position = {values[0], values[1], values[2]};
    p.diameter = values[3];
    particles.push_back(p);
  }
  if (in.bad()) throw std::runtime_error(path + ": read error");
  if (particles.empty()) {
    throw std::runtime_error(path + ": holds no particles (expected lines of x y z diameter)");
  }
  return particles;
}

}  // namespace hopper
