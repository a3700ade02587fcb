#include "nn/checkpoint.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <limits>

#include "nn/layers.h"
#include "tests/error_message.h"
#include "tests/temp_dir.h"

namespace cotreg::nn {
namespace {

using ag::Tensor;

struct Model {
  MLP mlp = mlp_init<float>({3, 4, 2}, 1);
  NamedParams params() const {
    NamedParams p;
    mlp_params(mlp, "mlp.", p);
    return p;
  }
};

Checkpoint trained_checkpoint(Model& m, Optimizer& opt) {
  NamedParams p = m.params();
  for (auto& t : p.tensors) t.grad_data()[0] = 0.25f;
  optimizer_step(opt);
  std::mt19937_64 rng(99);
  rng();
  return checkpoint_capture(p, &opt, 17, 3, "{\"lr\": 0.0005}", rng_state_save(rng));
}

TEST(Checkpoint, RoundTripRestoresParamsOptimizerRngAndCounters) {
  Model a;
  Optimizer opt_a = adam_create(a.params(), AdamOptions{});
  Checkpoint c = trained_checkpoint(a, opt_a);
  const test::TempDir dir("ckpt_roundtrip");
  const std::string path = dir.file("ckpt_roundtrip.bin");
  checkpoint_save(path, c);
  for (const auto& e : std::filesystem::directory_iterator(dir.path))
    EXPECT_EQ(e.path().string().find("ckpt_roundtrip.bin.tmp"), std::string::npos) << "temp file left behind";

  Model b;  // same architecture, different values (seed 1 too, so perturb)
  NamedParams pb = b.params();
  for (auto& t : pb.tensors) t.data()[0] += 1.0f;
  Optimizer opt_b = adam_create(pb, AdamOptions{});
  Checkpoint l = checkpoint_load(path);
  checkpoint_restore(l, pb, &opt_b);
  NamedParams pa = a.params();
  for (size_t k = 0; k < pa.size(); ++k) EXPECT_EQ(pa.tensors[k].to_vector(), pb.tensors[k].to_vector()) << pa.names[k];
  EXPECT_EQ(opt_b.step, 1);
  EXPECT_EQ(opt_b.m, opt_a.m);
  EXPECT_EQ(opt_b.v, opt_a.v);
  EXPECT_EQ(l.step, 17);
  EXPECT_EQ(l.epoch, 3);
  EXPECT_EQ(l.config, "{\"lr\": 0.0005}");
  std::mt19937_64 rng(99);
  rng();
  std::mt19937_64 restored = rng_state_load(l.rng_state);
  EXPECT_EQ(restored(), rng());
}

TEST(Checkpoint, MismatchedModelNamesEveryMissingExtraAndMisShapedTensor) {
  Model a;
  Checkpoint c = checkpoint_capture(a.params(), nullptr, 0, 0, "", "");
  NamedParams other;
  other.add("mlp.0.weight", Tensor::zeros({4, 3}).set_requires_grad());   // matches
  other.add("mlp.0.bias", Tensor::zeros({5}).set_requires_grad());        // wrong shape
  other.add("head.weight", Tensor::zeros({2, 2}).set_requires_grad());    // missing from the file
  Tensor before = other.tensors[0].clone();
  const std::string msg = test::error_message([&] { checkpoint_restore(c, other, nullptr); });
  EXPECT_NE(msg.find("'mlp.0.bias' has shape (4) in the checkpoint but (5)"), std::string::npos) << msg;
  EXPECT_NE(msg.find("missing parameter tensor 'head.weight'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("unexpected parameter tensor 'mlp.1.weight'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("unexpected parameter tensor 'mlp.1.bias'"), std::string::npos) << msg;
  EXPECT_EQ(other.tensors[0].to_vector(), before.to_vector());  // nothing restored on error
  Optimizer opt = sgd_create(a.params(), SgdOptions{});
  NamedParams pa = a.params();
  EXPECT_NE(
      test::error_message([&] { checkpoint_restore(c, pa, &opt); }).find("no optimizer state"),
      std::string::npos);
  // Adam state into a run with SGD: refused, both named.
  Optimizer adam = adam_create(a.params(), AdamOptions{});
  const Checkpoint with_adam = checkpoint_capture(a.params(), &adam, 0, 0, "", "");
  EXPECT_NE(test::error_message([&] {
              checkpoint_restore(with_adam, pa, &opt);
            }).find("the checkpoint holds Adam state, the run uses SGD"),
            std::string::npos);
}

TEST(Checkpoint, CorruptedVersionChecksumAndTruncationAreDetected) {
  Model a;
  const test::TempDir dir("ckpt_bad");
  const std::string path = dir.file("ckpt_bad.bin");
  checkpoint_save(path, checkpoint_capture(a.params(), nullptr, 1, 1, "cfg", ""));
  std::string bytes;
  {
    std::ifstream f(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  }
  auto write = [&](const std::string& name, const std::string& b) {
    std::ofstream(dir.file(name), std::ios::binary) << b;
    return dir.file(name);
  };
  std::string v3 = bytes;
  v3[8] = 3;
  EXPECT_NE(
      test::error_message([&] { checkpoint_load(write("v3.bin", v3)); }).find("format version 3"),
      std::string::npos);
  std::string v2 = bytes;  // says it holds a parameter average, but the payload ends before one
  v2[8] = 2;
  EXPECT_NE(
      test::error_message([&] { checkpoint_load(write("v2.bin", v2)); }).find("cannot be decoded"),
      std::string::npos);
  std::string flipped = bytes;
  flipped[bytes.size() - 5] ^= 0x40;
  EXPECT_NE(test::error_message([&] {
              checkpoint_load(write("flip.bin", flipped));
            }).find("checksum mismatch"),
            std::string::npos);
  EXPECT_NE(test::error_message([&] {
              checkpoint_load(write("trunc.bin", bytes.substr(0, bytes.size() - 10)));
            }).find("truncated"),
            std::string::npos);
  EXPECT_NE(test::error_message([&] {
              checkpoint_load(write("magic.bin", "hello world, not a checkpoint at all"));
            }).find("bad magic"),
            std::string::npos);
  EXPECT_NE(test::error_message([&] {
              checkpoint_load(dir.file("does_not_exist.bin"));
            }).find("cannot open"),
            std::string::npos);
  const std::string folder = dir.path;  // a directory: named in the error, not a library message
  EXPECT_NE(test::error_message([&] { checkpoint_load(folder); }).find(folder + ": is a directory"),
            std::string::npos);
  EXPECT_NO_THROW(checkpoint_load(path));
  EXPECT_NE(test::error_message([&] {
              checkpoint_load(write("flip.bin", flipped));
            }).find(dir.file("flip.bin")),
            std::string::npos);
  EXPECT_NE(test::error_message([&] {
              checkpoint_load(write("long.bin", bytes + "xx"));
            }).find("trailing bytes"),
            std::string::npos);
  EXPECT_THROW(rng_state_load("not a generator state"), Error);
}

// The save goes to a temporary renamed over the old file: another name of the old file (a
// hard link, or a reader that has it open) keeps the old checkpoint whole.
// A checkpoint is checksummed, but a NaN written into it (or edited in with the checksum
// recomputed) is refused at restore naming the tensor, not found later as NaN features on a pair.
TEST(Checkpoint, ANonFiniteTensorIsRefusedNamingIt) {
  Model a;
  Optimizer opt = adam_create(a.params(), AdamOptions{});
  Checkpoint c = trained_checkpoint(a, opt);
  const test::TempDir dir("ckpt_nan");
  for (const float bad :
       {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    Checkpoint n = c;
    n.params[1].values[2] = bad;
    n.params[1].values[3] = bad;
    checkpoint_save(dir.file("nan.bin"), n);
    const Checkpoint l = checkpoint_load(dir.file("nan.bin"));  // the bytes are intact
    NamedParams p = a.params();
    const std::string msg = test::error_message([&] { checkpoint_restore(l, p, nullptr); });
    const std::string want = "checkpoint: parameter tensor '" + c.params[1].name +
                             "' holds 2 NaN/Inf values (the first at index 2)";
    EXPECT_EQ(msg.rfind(want, 0), 0u) << msg;
  }
  Checkpoint m = c;
  m.optimizer_state[0].values[0] = std::numeric_limits<float>::quiet_NaN();
  NamedParams p = a.params();
  EXPECT_NE(test::error_message([&] { checkpoint_restore(m, p, &opt); }).find("optimizer tensor '"),
            std::string::npos);
}

TEST(Checkpoint, SaveReplacesTheFileAtomically) {
  Model a;
  const test::TempDir dir("ckpt_atomic");
  const std::string path = dir.file("c.bin");
  checkpoint_save(path, checkpoint_capture(a.params(), nullptr, 1, 1, "first", ""));
  std::filesystem::create_hard_link(path, dir.file("old.bin"));
  checkpoint_save(path, checkpoint_capture(a.params(), nullptr, 2, 1, "second", ""));
  EXPECT_EQ(checkpoint_load(path).step, 2);
  EXPECT_EQ(checkpoint_load(dir.file("old.bin")).step, 1);
}

// A checkpoint with a parameter average is version 2 and restores it bit for bit; one without
// stays version 1, byte for byte what this format wrote before averages existed.
TEST(Checkpoint, ParameterAverageRoundTripsAndFilesWithoutOneStayVersion1) {
  Model a;
  Optimizer opt = adam_create(a.params(), AdamOptions{});
  ParamAverage avg = param_average_create(a.params(), 0.9);
  Checkpoint c = trained_checkpoint(a, opt);
  param_average_update(avg);
  const test::TempDir dir("ckpt_avg");
  const std::string plain = dir.file("plain.bin"), with = dir.file("with.bin");
  checkpoint_save(plain, c);
  checkpoint_capture_average(c, avg);
  checkpoint_save(with, c);
  const auto version = [](const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    f.seekg(8);
    return f.get();
  };
  EXPECT_EQ(version(plain), 1);
  EXPECT_EQ(version(with), 2);
  EXPECT_TRUE(checkpoint_load(plain).averages.empty());

  Model b;
  ParamAverage back = param_average_create(b.params(), 0.9);
  const Checkpoint l = checkpoint_load(with);
  checkpoint_restore_average(l, back);
  EXPECT_EQ(back.values, avg.values);
  EXPECT_EQ(back.updates, 1);
  NamedParams pb = b.params();
  Optimizer opt_b = adam_create(pb, AdamOptions{});
  checkpoint_restore(l, pb, &opt_b);  // the version-1 fields decode as before
  EXPECT_EQ(opt_b.m, opt.m);

  ParamAverage other_decay = param_average_create(b.params(), 0.99);
  EXPECT_NE(
      test::error_message([&] { checkpoint_restore_average(l, other_decay); }).find("decay 0.9"),
      std::string::npos);
  EXPECT_NE(test::error_message([&] {
              checkpoint_restore_average(checkpoint_load(plain), back);
            }).find("no parameter average"),
            std::string::npos);
  NamedParams wrong;
  wrong.add("mlp.0.weight", Tensor::zeros({4, 3}).set_requires_grad());
  ParamAverage partial = param_average_create(wrong, 0.9);
  const std::vector<std::vector<float>> before = partial.values;
  const std::string msg = test::error_message([&] { checkpoint_restore_average(l, partial); });
  EXPECT_NE(msg.find("unexpected average tensor 'avg.mlp.1.bias'"), std::string::npos) << msg;
  EXPECT_EQ(partial.values, before);  // nothing restored on error
}

}  // namespace
}  // namespace cotreg::nn
