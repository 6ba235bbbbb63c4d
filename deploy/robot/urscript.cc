#include "deploy/robot/urscript.h"

#include <sstream>

namespace packtree::deploy::robot {
namespace {

// Each line of a (possibly multi-line) snippet, indented as a statement of the program.
void AppendSnippet(std::ostringstream& out, const std::string& snippet) {
  std::istringstream lines(snippet);
  std::string line;
  while (std::getline(lines, line))
    if (!line.empty()) out << "  " << line << "\n";
}

}  // namespace

std::string GenerateUrScript(const PickPlacePlan& plan, const CellConfig& c, int32_t marker) {
  std::ostringstream out;
  const auto& b = plan.placement.box;
  out << "def packtree_pick_place_" << marker << "():\n";
  out << "  # packtree: place (" << b.x << ", " << b.y << ", " << b.z << ") size (" << b.l << ", "
      << b.w << ", " << b.h << ") orientation " << plan.placement.orientation << "\n";
  out << "  set_tcp(" << FormatPose(c.tcp_offset) << ")\n";
  for (const Motion& m : plan.motions) {
    out << "  # " << m.label << "\n";
    switch (m.kind) {
      case Motion::Kind::kMoveJ:
      case Motion::Kind::kMoveL:
        out << "  " << (m.kind == Motion::Kind::kMoveJ ? "movej(" : "movel(") << FormatPose(m.pose)
            << ", a=" << FormatNumber(m.speed.accel) << ", v=" << FormatNumber(m.speed.speed)
            << ")\n";
        break;
      case Motion::Kind::kGripperOpen:
      case Motion::Kind::kGripperClose:
        AppendSnippet(out, m.kind == Motion::Kind::kGripperOpen ? c.gripper_open : c.gripper_close);
        out << "  sleep(" << FormatNumber(c.gripper_settle_s) << ")\n";
        break;
    }
  }
  out << "  write_output_integer_register(" << kMarkerRegister << ", " << marker << ")\n";
  out << "  textmsg(\"packtree: pick-and-place " << marker << " done\")\n";
  out << "end\n";
  return out.str();
}

}  // namespace packtree::deploy::robot
