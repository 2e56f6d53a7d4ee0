// The model-ready folder reader: traj_data.pkl written by /usr/bin/python3 + numpy (pickle protocols 2 to 5,
// float64 / float32 / big-endian / Fortran-ordered arrays, lists, numpy scalars) read back exactly; hostile and broken
// pickles refused with the reason; a folder with splits, data_config.yaml and uni_export.json.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>

#include "uni_nav/eval/dataset.h"
#include "uni_nav/eval/pickle_reader.h"

namespace fs = std::filesystem;
using namespace uni_nav::eval;

namespace {

const char* kWriter = R"(
import os, pickle, sys
import numpy as np
out = sys.argv[1]
n = 7
pos = np.stack([np.arange(n) * 0.25 + 0.125, np.sin(np.arange(n)) * 1e-3 - 7.5], axis=1)
yaw = np.linspace(-3.1, 3.1, n)
def dump(name, obj, proto):
    with open(os.path.join(out, name), "wb") as f:
        pickle.dump(obj, f, protocol=proto)
for proto in (2, 3, 4, 5):
    dump(f"p{proto}.pkl", {"position": pos, "yaw": yaw}, proto)
dump("f32.pkl", {"position": pos.astype(np.float32), "yaw": yaw.astype(np.float32)}, 4)
dump("bigendian.pkl", {"position": pos.astype(">f8"), "yaw": yaw.astype(">f8")}, 4)
dump("fortran.pkl", {"position": np.asfortranarray(pos), "yaw": yaw}, 4)
dump("fortran5.pkl", {"position": np.asfortranarray(pos), "yaw": yaw}, 5)
dump("lists.pkl", {"position": pos.tolist(), "yaw": [np.float64(v) for v in yaw]}, 4)
dump("yaw_column.pkl", {"position": pos, "yaw": yaw[:, None]}, 4)
dump("int.pkl", {"position": (pos * 0).astype(np.int64) + np.arange(n)[:, None], "yaw": np.zeros(n, np.int32)}, 3)
dump("extra.pkl", {"position": pos, "yaw": yaw, "meta": {"outing": "x", "n": 7, "ok": True, "t": (1.5, None)}}, 4)
dump("bad_shape.pkl", {"position": pos[:, :1], "yaw": yaw}, 4)
dump("short_yaw.pkl", {"position": pos, "yaw": yaw[:-1]}, 4)
dump("no_yaw.pkl", {"position": pos}, 4)
dump("nan.pkl", {"position": pos * np.nan, "yaw": yaw}, 4)
class Evil:
    def __reduce__(self):
        return (os.system, ("echo owned",))
dump("evil.pkl", {"position": Evil(), "yaw": yaw}, 4)
with open(os.path.join(out, "p4.pkl"), "rb") as f:
    data = f.read()
with open(os.path.join(out, "truncated.pkl"), "wb") as f:
    f.write(data[: len(data) // 2])
with open(os.path.join(out, "expected.txt"), "w") as f:
    for p, y in zip(pos, yaw):
        f.write(f"{p[0]!r} {p[1]!r} {y!r}\n")
)";

class EvalDataset : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("eval_dataset_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    std::ofstream(dir_ / "writer.py") << kWriter;
    const std::string cmd = "/usr/bin/python3 " + (dir_ / "writer.py").string() + " " + dir_.string();
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    std::ifstream e(dir_ / "expected.txt");
    double x, y, w;
    while (e >> x >> y >> w) {
      pos_.push_back({x, y});
      yaw_.push_back(w);
    }
    ASSERT_EQ(pos_.size(), 7u);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string file(const std::string& name) const { return (dir_ / name).string(); }

  fs::path dir_;
  std::vector<std::array<double, 2>> pos_;
  std::vector<double> yaw_;
};

}  // namespace

TEST_F(EvalDataset, ReadsTrajDataOfEveryProtocolExactly) {
  for (const char* name : {"p2.pkl", "p3.pkl", "p4.pkl", "p5.pkl", "bigendian.pkl", "fortran.pkl", "fortran5.pkl",
                           "lists.pkl", "yaw_column.pkl", "extra.pkl"}) {
    Trajectory t;
    const Status s = readTrajData(file(name), &t);
    ASSERT_TRUE(s.ok()) << name << ": " << s.message;
    ASSERT_EQ(t.frames(), 7) << name;
    for (int i = 0; i < 7; ++i) {
      EXPECT_EQ(t.position[i][0], pos_[i][0]) << name << " " << i;
      EXPECT_EQ(t.position[i][1], pos_[i][1]) << name << " " << i;
      EXPECT_EQ(t.yaw[i], yaw_[i]) << name << " " << i;
    }
  }
  Trajectory f;
  ASSERT_TRUE(readTrajData(file("f32.pkl"), &f).ok());
  for (int i = 0; i < 7; ++i) {
    EXPECT_EQ(f.position[i][0], static_cast<double>(static_cast<float>(pos_[i][0])));
    EXPECT_EQ(f.yaw[i], static_cast<double>(static_cast<float>(yaw_[i])));
  }
  Trajectory n;
  ASSERT_TRUE(readTrajData(file("int.pkl"), &n).ok());
  EXPECT_EQ(n.position[3][0], 3.0);
  EXPECT_EQ(n.position[3][1], 3.0);
}

TEST_F(EvalDataset, RefusesBadAndHostilePickles) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"evil.pkl", "system"},           {"evil.pkl", "does not allow"}, {"truncated.pkl", "truncated"},
      {"bad_shape.pkl", "expected (N, 2)"}, {"short_yaw.pkl", "6 values for 7"}, {"no_yaw.pkl", "'yaw'"},
      {"nan.pkl", "non-finite"},        {"missing.pkl", "cannot open"},  {"expected.txt", "not a readable pickle"}};
  for (const auto& c : cases) {
    Trajectory t;
    const Status s = readTrajData(file(c.first), &t);
    ASSERT_FALSE(s.ok()) << c.first;
    EXPECT_NE(s.message.find(c.second), std::string::npos) << c.first << ": " << s.message;
    EXPECT_NE(s.message.find(c.first), std::string::npos) << "names the file: " << s.message;
  }
  // nested values of the extra entry
  PyValuePtr v;
  std::string err;
  ASSERT_TRUE(readPickleFile(file("extra.pkl"), &v, &err)) << err;
  const PyValue* meta = v->find("meta");
  ASSERT_NE(meta, nullptr);
  EXPECT_EQ(meta->find("outing")->text, "x");
  EXPECT_EQ(meta->find("n")->integer, 7);
  EXPECT_TRUE(meta->find("ok")->boolean);
  EXPECT_EQ(meta->find("t")->items.size(), 2u);
  EXPECT_EQ(meta->find("t")->items[1]->kind, PyValue::Kind::kNone);
}

TEST_F(EvalDataset, LoadsASplitWithConfigAndOutings) {
  const fs::path root = dir_ / "root", ds = root / "uni";
  for (const char* tn : {"walk1_seg0", "walk1_seg2_part1", "walk2_seg0", "plain"}) {
    fs::create_directories(ds / tn);
    fs::copy_file(file("p4.pkl"), ds / tn / "traj_data.pkl");
    std::ofstream(ds / tn / "0.jpg") << "x";
    std::ofstream(ds / tn / "6.jpg") << "x";
  }
  fs::create_directories(root / "data_splits" / "uni" / "test");
  std::ofstream(root / "data_splits" / "uni" / "test" / "traj_names.txt")
      << "walk1_seg0\nwalk1_seg2_part1\n\nwalk2_seg0\nplain\n";
  std::ofstream(root / "data_config.yaml") << "# comment\nother:\n  metric_waypoint_spacing: 1.0\nuni:\n"
                                              "  metric_waypoint_spacing: 0.24 # moving mean\n";
  std::ofstream(ds / "uni_export.json") << R"({"trajectories": [{"name": "walk2_seg0", "outing": "outing_B"}]})";
  DatasetOptions o;
  o.data_folder = ds.string();
  DatasetSplit split;
  Status s = loadDatasetSplit(o, &split);
  ASSERT_TRUE(s.ok()) << s.message;
  EXPECT_EQ(split.name, "uni");
  EXPECT_DOUBLE_EQ(split.metric_waypoint_spacing, 0.24);
  ASSERT_EQ(split.trajectories.size(), 4u);
  EXPECT_EQ(split.trajectories[0].outing, "walk1");
  EXPECT_EQ(split.trajectories[1].outing, "walk1");
  EXPECT_EQ(split.trajectories[2].outing, "outing_B");
  EXPECT_EQ(split.trajectories[3].outing, "plain");
  EXPECT_EQ(split.frames(), 28);
  EXPECT_EQ(split.trajectories[0].imagePath(3), (ds / "walk1_seg0" / "3.jpg").string());
  // the spacing option overrides the config
  o.metric_waypoint_spacing = 0.5;
  ASSERT_TRUE(loadDatasetSplit(o, &split).ok());
  EXPECT_DOUBLE_EQ(split.metric_waypoint_spacing, 0.5);
  o.metric_waypoint_spacing = 0.0;
  // errors
  o.split = "train";
  s = loadDatasetSplit(o, &split);
  EXPECT_NE(s.message.find("train"), std::string::npos) << s.message;
  o.split = "test";
  std::ofstream(ds / "plain" / "7.jpg") << "x";
  s = loadDatasetSplit(o, &split);
  EXPECT_NE(s.message.find("7.jpg exists"), std::string::npos) << s.message;
  fs::remove(ds / "plain" / "7.jpg");
  fs::remove(ds / "plain" / "6.jpg");
  s = loadDatasetSplit(o, &split);
  EXPECT_NE(s.message.find("6.jpg is missing"), std::string::npos) << s.message;
  std::ofstream(ds / "plain" / "6.jpg") << "x";
  std::ofstream(root / "data_config.yaml") << "other:\n  metric_waypoint_spacing: 1.0\n";
  s = loadDatasetSplit(o, &split);
  EXPECT_NE(s.message.find("no 'uni:"), std::string::npos) << s.message;
  o.data_folder = (root / "nothing").string();
  EXPECT_FALSE(loadDatasetSplit(o, &split).ok());
}

TEST(EvalDatasetNames, OutingFromTrajectoryName) {
  EXPECT_EQ(outingFromName("2026-05-01_walk_seg3"), "2026-05-01_walk");
  EXPECT_EQ(outingFromName("a_seg12_part2"), "a");
  EXPECT_EQ(outingFromName("a_segment"), "a_segment");
  EXPECT_EQ(outingFromName("x"), "x");
}
