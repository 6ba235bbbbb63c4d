// URScript golden files: the program for a fixed plan at yaw 0 and at yaw 90, compared with
// tests/deploy/robot/golden/*.script. Regenerate them only on purpose:
//   PACKTREE_UPDATE_GOLDEN=1 build/tests/deploy/robot/deploy_robot_geometry_test
#include "deploy/robot/urscript.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <sstream>

namespace packtree::deploy::robot {
namespace {

std::string GoldenPath(const std::string& name) {
  const char* root = std::getenv("PACKTREE_SOURCE_DIR");
  return std::string(root ? root : ".") + "/tests/deploy/robot/golden/" + name;
}

void CheckGolden(const std::string& name, const std::string& text) {
  const std::string path = GoldenPath(name);
  if (std::getenv("PACKTREE_UPDATE_GOLDEN")) {
    std::ofstream(path) << text;
    GTEST_SKIP() << "regenerated " << path;
  }
  std::ifstream in(path);
  ASSERT_TRUE(in.good()) << "missing golden file " << path;
  std::stringstream golden;
  golden << in.rdbuf();
  EXPECT_EQ(text, golden.str()) << "differs from " << path;
}

PickPlacePlan Plan(const CellConfig& c, const GridPlacement& p) {
  ContainerFrame frame;
  frame.base_from_container.r = RotationZ(0.25);
  frame.base_from_container.t = {0.45, -0.2, 0.02};
  StatusOr<PickPlacePlan> plan = PlanPickPlace(c, frame, {{0.2, -0.45, 0.08}, 0.4, 0.06}, p);
  EXPECT_TRUE(plan.ok());
  return *plan;
}

TEST(UrScriptTest, GoldenYawZero) {
  const CellConfig c;
  CheckGolden("pick_place_yaw0.script", GenerateUrScript(Plan(c, {{2, 3, 0, 3, 2, 3}, 0}), c, 7));
}

TEST(UrScriptTest, GoldenYawNinetyWithASnippetGripper) {
  CellConfig c;
  c.gripper_open = "rq_open_and_wait()";
  c.gripper_close = "rq_close_and_wait()\nsleep(0.05)";
  c.gripper_settle_s = 0.2;
  CheckGolden("pick_place_yaw90.script", GenerateUrScript(Plan(c, {{5, 1, 2, 2, 3, 3}, 1}), c, 12));
}

TEST(UrScriptTest, ProgramShape) {
  const CellConfig c;
  const std::string s = GenerateUrScript(Plan(c, {{2, 3, 0, 3, 2, 3}, 0}), c, 99);
  EXPECT_EQ(s.rfind("def packtree_pick_place_99():\n", 0), 0u);
  EXPECT_NE(s.find("  write_output_integer_register(0, 99)\n"), std::string::npos);
  EXPECT_EQ(s.substr(s.size() - 4), "end\n");
  // Every move carries a= and v= from the config.
  size_t moves = 0;
  for (size_t at = s.find("move"); at != std::string::npos; at = s.find("move", at + 1)) {
    ++moves;
    const std::string line = s.substr(at, s.find('\n', at) - at);
    EXPECT_NE(line.find(", a="), std::string::npos) << line;
    EXPECT_NE(line.find(", v="), std::string::npos) << line;
  }
  EXPECT_EQ(moves, 6u);
}

}  // namespace
}  // namespace packtree::deploy::robot
