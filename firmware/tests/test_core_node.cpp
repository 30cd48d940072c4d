// The node state table (firmware/core/README.md), checked cell by cell.
#include "check.h"
#include "core/codes.h"
#include "core/node.h"

using turbot::core::decide;
using turbot::core::NodeDecision;
using turbot::core::NodeState;
namespace code = turbot::core::code;

namespace {

constexpr NodeState B = NodeState::kBoot;
constexpr NodeState P = NodeState::kPreop;
constexpr NodeState H = NodeState::kHoming;
constexpr NodeState R = NodeState::kReady;
constexpr NodeState E = NodeState::kEnabled;
constexpr NodeState F = NodeState::kFault;
constexpr NodeState X = NodeState::kEstop;

struct Cell {
  NodeState from;
  uint8_t command;
  bool homed;
  uint8_t result;
  NodeState to;
};

}  // namespace

int main() {
  // command: 1 START 2 STOP 3 ENTER_PREOP 4 RESET 5 CLEAR_FAULTS 6 ESTOP_RELEASE
  const Cell table[] = {
      // PREOP
      {P, 1, false, code::kNotHomed, P},
      {P, 2, false, code::kOk, P},
      {P, 3, false, code::kOk, P},
      {P, 4, false, code::kOk, P},
      {P, 5, false, code::kOk, P},
      {P, 6, false, code::kWrongState, P},
      // HOMING
      {H, 1, false, code::kBusy, H},
      {H, 2, false, code::kOk, P},
      {H, 2, true, code::kOk, R},
      {H, 3, false, code::kBusy, H},
      {H, 4, false, code::kBusy, H},
      {H, 5, false, code::kOk, H},
      {H, 6, false, code::kWrongState, H},
      // READY
      {R, 1, true, code::kOk, E},
      {R, 2, true, code::kOk, R},
      {R, 3, true, code::kOk, P},
      {R, 4, true, code::kOk, P},
      {R, 5, true, code::kOk, R},
      {R, 6, true, code::kWrongState, R},
      // ENABLED
      {E, 1, true, code::kOk, E},
      {E, 2, true, code::kOk, R},
      {E, 3, true, code::kWrongState, E},
      {E, 4, true, code::kWrongState, E},
      {E, 5, true, code::kOk, E},
      {E, 6, true, code::kWrongState, E},
      // FAULT
      {F, 1, true, code::kFaultActive, F},
      {F, 2, true, code::kOk, F},
      {F, 3, true, code::kFaultActive, F},
      {F, 4, true, code::kOk, P},
      {F, 5, true, code::kOk, R},
      {F, 5, false, code::kOk, P},
      {F, 6, true, code::kWrongState, F},
      // ESTOP: only the release, into FAULT
      {X, 1, true, code::kEstopActive, X},
      {X, 2, true, code::kEstopActive, X},
      {X, 3, true, code::kEstopActive, X},
      {X, 4, true, code::kEstopActive, X},
      {X, 5, true, code::kEstopActive, X},
      {X, 6, true, code::kOk, F},
      {X, 6, false, code::kOk, F},
      // BOOT accepts nothing
      {B, 1, false, code::kWrongState, B},
      {B, 4, false, code::kWrongState, B},
  };
  for (const Cell& c : table) {
    const NodeDecision d = decide(c.from, c.command, c.homed);
    const bool ok = d.result == c.result && d.next == c.to;
    if (!ok) {
      std::printf("  state %u command %u homed %d: got %u -> %u, expected %u -> %u\n",
                  static_cast<unsigned>(c.from), c.command, c.homed, d.result,
                  static_cast<unsigned>(d.next), c.result, static_cast<unsigned>(c.to));
    }
    CHECK(ok);
  }
  // Unknown commands in every state.
  const NodeState all[] = {B, P, H, R, E, F, X};
  for (NodeState s : all) {
    for (uint8_t cmd : {uint8_t{0}, uint8_t{7}, uint8_t{255}}) {
      const NodeDecision d = decide(s, cmd, true);
      CHECK_EQ(d.result, code::kUnknownCommand);
      CHECK(d.next == s);
    }
  }
  // Motion and homing acceptance per state.
  CHECK_EQ(turbot::core::motion_refusal(E), code::kOk);
  CHECK_EQ(turbot::core::motion_refusal(P), code::kNotHomed);
  CHECK_EQ(turbot::core::motion_refusal(R), code::kWrongState);
  CHECK_EQ(turbot::core::motion_refusal(H), code::kBusy);
  CHECK_EQ(turbot::core::motion_refusal(F), code::kFaultActive);
  CHECK_EQ(turbot::core::motion_refusal(X), code::kEstopActive);
  CHECK_EQ(turbot::core::motion_refusal(B), code::kWrongState);
  CHECK_EQ(turbot::core::homing_refusal(P), code::kOk);
  CHECK_EQ(turbot::core::homing_refusal(R), code::kOk);
  CHECK_EQ(turbot::core::homing_refusal(E), code::kWrongState);
  CHECK_EQ(turbot::core::homing_refusal(H), code::kBusy);
  CHECK_EQ(turbot::core::homing_refusal(F), code::kFaultActive);
  CHECK_EQ(turbot::core::homing_refusal(X), code::kEstopActive);
  return check::finish("test_core_node");
}
