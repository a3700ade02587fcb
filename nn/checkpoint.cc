#include "nn/checkpoint.h"

#include <algorithm>
#include <cereal/archives/portable_binary.hpp>
#include <cereal/types/string.hpp>
#include <cereal/types/vector.hpp>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include "pipeline/io/file_util.h"

namespace cotreg::nn {

namespace {
constexpr char kMagic[8] = {'C', 'O', 'T', 'R', 'E', 'G', 'C', 'K'};

TensorRecord record_of(const std::string& name, const ag::Shape& shape, const float* v, int64_t n) {
  return TensorRecord{name, shape, std::vector<float>(v, v + n)};
}

void put_le(std::string& out, uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
uint64_t get_le(const std::string& in, size_t pos, int bytes) {
  uint64_t v = 0;
  for (int i = 0; i < bytes; ++i) v |= static_cast<uint64_t>(static_cast<unsigned char>(in[pos + i])) << (8 * i);
  return v;
}

// name -> record, rejecting duplicates.
std::map<std::string, const TensorRecord*> index_records(const std::vector<TensorRecord>& recs, const char* what) {
  std::map<std::string, const TensorRecord*> m;
  for (const auto& r : recs) {
    COTREG_CHECK(m.emplace(r.name, &r).second, "checkpoint: duplicate " << what << " tensor '" << r.name << "'");
    COTREG_CHECK(static_cast<int64_t>(r.values.size()) == ag::shape_numel(r.shape),
                 "checkpoint: tensor '" << r.name << "' holds " << r.values.size() << " values for shape " << ag::shape_str(r.shape));
    // A checksum only says the bytes are the ones written: a NaN written (or edited in and the
    // checksum recomputed) would otherwise surface far away, as "features have NaN" on a pair.
    const auto bad =
        std::find_if(r.values.begin(), r.values.end(), [](float v) { return !std::isfinite(v); });
    COTREG_CHECK(bad == r.values.end(),
                 "checkpoint: " << what << " tensor '" << r.name << "' holds "
                                << std::count_if(r.values.begin(), r.values.end(),
                                                 [](float v) { return !std::isfinite(v); })
                                << " NaN/Inf values (the first at index "
                                << (bad - r.values.begin()) << ")");
  }
  return m;
}

// Appends "missing"/"unexpected"/"shape" problems of matching `want` (name, shape) to recs.
void match(const std::map<std::string, const TensorRecord*>& have, const std::vector<std::pair<std::string, ag::Shape>>& want,
           const char* what, std::vector<std::string>& problems) {
  std::map<std::string, bool> wanted;
  for (const auto& [name, shape] : want) {
    wanted[name] = true;
    auto it = have.find(name);
    if (it == have.end()) problems.push_back(std::string("missing ") + what + " tensor '" + name + "' " + ag::shape_str(shape));
    else if (it->second->shape != shape)
      problems.push_back(std::string(what) + " tensor '" + name + "' has shape " + ag::shape_str(it->second->shape) +
                         " in the checkpoint but " + ag::shape_str(shape) + " in the model");
  }
  for (const auto& [name, rec] : have)
    if (!wanted.count(name)) problems.push_back(std::string("unexpected ") + what + " tensor '" + name + "' " + ag::shape_str(rec->shape));
}

// Throws one error "<what> does not match the model (N problems):" listing them, if any.
void throw_if_problems(const std::vector<std::string>& problems, const char* what) {
  if (problems.empty()) return;
  std::ostringstream os;
  os << what << " does not match the model (" << problems.size() << " problems):";
  for (const auto& p : problems) os << "\n  " << p;
  COTREG_CHECK(false, os.str());
}

std::string optimizer_kind_name(int32_t kind) {
  if (kind == static_cast<int32_t>(OptimizerKind::kAdam)) return "Adam";
  if (kind == static_cast<int32_t>(OptimizerKind::kSgd)) return "SGD";
  return "unknown optimizer (" + std::to_string(kind) + ")";
}

}  // namespace

uint64_t fnv1a64(const char* data, size_t n) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (size_t i = 0; i < n; ++i) {
    h ^= static_cast<unsigned char>(data[i]);
    h *= 0x100000001b3ULL;
  }
  return h;
}

std::string fnv1a64_hex(std::string_view bytes) {
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx",
                static_cast<unsigned long long>(fnv1a64(bytes.data(), bytes.size())));
  return hex;
}

Checkpoint checkpoint_capture(const NamedParams& params, const Optimizer* opt, int64_t step, int64_t epoch,
                              const std::string& config, const std::string& rng_state) {
  Checkpoint c;
  c.step = step;
  c.epoch = epoch;
  c.config = config;
  c.rng_state = rng_state;
  for (size_t k = 0; k < params.size(); ++k) {
    const ag::Tensor& t = params.tensors[k];
    ag::check_contiguous(t, "checkpoint_capture");
    c.params.push_back(record_of(params.names[k], t.shape, t.data(), t.numel()));
  }
  if (opt) {
    c.has_optimizer = true;
    c.optimizer_kind = static_cast<int32_t>(opt->kind);
    c.optimizer_step = opt->step;
    for (size_t k = 0; k < opt->params.size(); ++k) {
      const ag::Shape& s = opt->params.tensors[k].shape;
      c.optimizer_state.push_back(record_of("m." + opt->params.names[k], s, opt->m[k].data(), opt->m[k].size()));
      if (!opt->v.empty())
        c.optimizer_state.push_back(record_of("v." + opt->params.names[k], s, opt->v[k].data(), opt->v[k].size()));
    }
  }
  return c;
}

void checkpoint_restore(const Checkpoint& c, NamedParams& params, Optimizer* opt) {
  std::vector<std::string> problems;
  std::vector<std::pair<std::string, ag::Shape>> want;
  for (size_t k = 0; k < params.size(); ++k) want.emplace_back(params.names[k], params.tensors[k].shape);
  const auto have = index_records(c.params, "parameter");
  match(have, want, "parameter", problems);
  std::map<std::string, const TensorRecord*> have_opt;
  if (opt) {
    if (!c.has_optimizer) problems.push_back("the checkpoint has no optimizer state");
    else if (c.optimizer_kind != static_cast<int32_t>(opt->kind))
      problems.push_back("the checkpoint holds " + optimizer_kind_name(c.optimizer_kind) + " state, the run uses " +
                         optimizer_kind_name(static_cast<int32_t>(opt->kind)));
    else {
      std::vector<std::pair<std::string, ag::Shape>> want_opt;
      for (size_t k = 0; k < opt->params.size(); ++k) {
        want_opt.emplace_back("m." + opt->params.names[k], opt->params.tensors[k].shape);
        if (opt->kind == OptimizerKind::kAdam) want_opt.emplace_back("v." + opt->params.names[k], opt->params.tensors[k].shape);
      }
      have_opt = index_records(c.optimizer_state, "optimizer");
      match(have_opt, want_opt, "optimizer", problems);
    }
  }
  throw_if_problems(problems, "checkpoint");
  for (size_t k = 0; k < params.size(); ++k) {
    const TensorRecord* r = have.at(params.names[k]);
    std::copy(r->values.begin(), r->values.end(), params.tensors[k].data());
  }
  if (opt) {
    opt->step = c.optimizer_step;
    for (size_t k = 0; k < opt->params.size(); ++k) {
      opt->m[k] = have_opt.at("m." + opt->params.names[k])->values;
      if (opt->kind == OptimizerKind::kAdam) opt->v[k] = have_opt.at("v." + opt->params.names[k])->values;
    }
  }
}

void checkpoint_capture_average(Checkpoint& c, const ParamAverage& a) {
  c.average_decay = a.decay;
  c.average_updates = a.updates;
  c.averages.clear();
  for (size_t k = 0; k < a.params.size(); ++k) {
    const ag::Tensor& t = a.params.tensors[k];
    c.averages.push_back(record_of("avg." + a.params.names[k], t.shape, a.values[k].data(),
                                   static_cast<int64_t>(a.values[k].size())));
  }
}

void checkpoint_restore_average(const Checkpoint& c, ParamAverage& a) {
  COTREG_CHECK(!c.averages.empty(), "checkpoint has no parameter average (the run that wrote it kept none)");
  COTREG_CHECK(c.average_decay == a.decay, "checkpoint's parameter average has decay " << c.average_decay
                                                                                       << ", this run's is " << a.decay);
  std::vector<std::pair<std::string, ag::Shape>> want;
  for (size_t k = 0; k < a.params.size(); ++k) want.emplace_back("avg." + a.params.names[k], a.params.tensors[k].shape);
  const auto have = index_records(c.averages, "average");
  std::vector<std::string> problems;
  match(have, want, "average", problems);
  throw_if_problems(problems, "checkpoint's parameter average");
  for (size_t k = 0; k < a.params.size(); ++k) a.values[k] = have.at("avg." + a.params.names[k])->values;
  a.updates = c.average_updates;
}

void checkpoint_save(const std::string& path, const Checkpoint& c) {
  const bool with_average = !c.averages.empty();
  std::ostringstream payload_os(std::ios::binary);
  {
    cereal::PortableBinaryOutputArchive ar(payload_os);
    ar(c);
    if (with_average) ar(c.average_decay, c.average_updates, c.averages);
  }
  const std::string payload = payload_os.str();
  std::string bytes(kMagic, kMagic + 8);  // the header, then the payload
  put_le(bytes, with_average ? kCheckpointVersionAverage : kCheckpointVersion, 4);
  put_le(bytes, fnv1a64(payload.data(), payload.size()), 8);
  put_le(bytes, payload.size(), 8);
  bytes += payload;
  io_write_file_atomic(path, bytes);  // temporary + rename, the temporary removed on failure
}

namespace {
// A read-only stream over bytes already in memory (the payload is decoded in place, not copied
// into a string stream).
struct MemoryBuf : std::streambuf {
  MemoryBuf(const char* b, const char* e) {
    char* p = const_cast<char*>(b);  // get area only: never written through
    setg(p, p, const_cast<char*>(e));
  }
};
}  // namespace

Checkpoint checkpoint_load(const std::string& path) {
  std::string data;
  try {
    data = io_read_file(path);  // one read; names the path (missing, a directory, unreadable)
  } catch (const Error& e) {
    throw Error(std::string("checkpoint_load: ") + e.what());
  }
  constexpr size_t kHeader = 8 + 4 + 8 + 8;
  COTREG_CHECK(data.size() >= kHeader && std::equal(kMagic, kMagic + 8, data.begin()),
               "checkpoint_load: '" << path << "' is not a cotreg checkpoint (bad magic or too short)");
  const uint32_t version = static_cast<uint32_t>(get_le(data, 8, 4));
  COTREG_CHECK(version == kCheckpointVersion || version == kCheckpointVersionAverage,
               "checkpoint_load: '" << path << "' has format version " << version << ", this build reads versions "
                                    << kCheckpointVersion << " and " << kCheckpointVersionAverage);
  const uint64_t checksum = get_le(data, 12, 8), size = get_le(data, 20, 8);
  COTREG_CHECK(data.size() - kHeader == size, "checkpoint_load: '" << path << "' is truncated or has trailing bytes (payload "
                                                                   << data.size() - kHeader << " bytes, header says " << size << ")");
  const uint64_t actual = fnv1a64(data.data() + kHeader, size);
  COTREG_CHECK(actual == checksum, "checkpoint_load: '" << path << "' checksum mismatch (stored " << std::hex << checksum
                                                         << ", computed " << actual << "): the file is corrupted");
  Checkpoint c;
  try {
    MemoryBuf buf(data.data() + kHeader, data.data() + data.size());
    std::istream is(&buf);
    cereal::PortableBinaryInputArchive ar(is);
    ar(c);
    if (version == kCheckpointVersionAverage) {
      ar(c.average_decay, c.average_updates, c.averages);
      COTREG_CHECK(!c.averages.empty(), "a version-2 file holds a parameter average, this one is empty");
    }
  } catch (const std::exception& e) {
    COTREG_CHECK(false, "checkpoint_load: '" << path << "' payload cannot be decoded: " << e.what());
  }
  return c;
}

std::string rng_state_save(const std::mt19937_64& rng) {
  std::ostringstream os;
  os << rng;
  return os.str();
}

std::mt19937_64 rng_state_load(const std::string& state) {
  std::mt19937_64 rng;
  std::istringstream is(state);
  is >> rng;
  COTREG_CHECK(!is.fail(), "rng_state_load: malformed RNG state");
  return rng;
}

}  // namespace cotreg::nn
