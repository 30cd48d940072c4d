// The node state machine as a pure table: which NODE_CONTROL command is
// accepted in which state, where it leads, and which code refuses it; and
// which state accepts motion and homing commands. The Unit performs the side
// effects of each transition (firmware/core/README.md has the full table and
// the reasons).
#pragma once

#include <cstdint>

#include "core/unit.h"

namespace turbot::core {

// NODE_CONTROL.command values (the DBC's VAL_ table).
enum class NodeCommand : uint8_t {
  kStart = 1,
  kStop = 2,
  kEnterPreop = 3,
  kReset = 4,
  kClearFaults = 5,
  kEstopRelease = 6,
};

struct NodeDecision {
  uint8_t result = 0;  // 0 = accepted, else the refusal code (state unchanged)
  NodeState next = NodeState::kBoot;
};

// all_homed: every joint homed (READY needs all ten).
NodeDecision decide(NodeState state, uint8_t command, bool all_homed);

// Refusal code for a motion command (JOINT_SETPOINT, configuration group) in
// this state: 0 only in ENABLED.
uint8_t motion_refusal(NodeState state);

// Refusal code for HOMING_COMMAND: 0 in PREOP and READY.
uint8_t homing_refusal(NodeState state);

// Whether the drives may be powered in this state (FAULT: see the reaction).
bool state_powers_drives(NodeState state);

}  // namespace turbot::core
