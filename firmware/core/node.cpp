#include "core/node.h"

#include "core/codes.h"

namespace turbot::core {

NodeDecision decide(NodeState s, uint8_t command, bool all_homed) {
  NodeDecision d;
  d.next = s;
  auto refuse = [&](uint8_t c) {
    d.result = c;
    d.next = s;
    return d;
  };
  auto go = [&](NodeState n) {
    d.result = code::kOk;
    d.next = n;
    return d;
  };
  if (command < static_cast<uint8_t>(NodeCommand::kStart) ||
      command > static_cast<uint8_t>(NodeCommand::kEstopRelease)) {
    return refuse(code::kUnknownCommand);
  }
  const auto cmd = static_cast<NodeCommand>(command);

  // E-stop is left only by a deliberate release, and only into FAULT (with
  // ESTOP latched), so a second deliberate CLEAR_FAULTS is needed to move.
  if (s == NodeState::kEstop) {
    return cmd == NodeCommand::kEstopRelease ? go(NodeState::kFault) : refuse(code::kEstopActive);
  }
  if (cmd == NodeCommand::kEstopRelease) return refuse(code::kWrongState);
  if (s == NodeState::kBoot) return refuse(code::kWrongState);

  switch (cmd) {
    case NodeCommand::kStart:
      if (s == NodeState::kReady || s == NodeState::kEnabled) return go(NodeState::kEnabled);
      if (s == NodeState::kPreop) return refuse(all_homed ? code::kWrongState : code::kNotHomed);
      if (s == NodeState::kHoming) return refuse(code::kBusy);
      return refuse(code::kFaultActive);
    case NodeCommand::kStop:
      // Idempotent where nothing moves; aborts homing; ENABLED decelerates.
      if (s == NodeState::kEnabled) return go(NodeState::kReady);
      if (s == NodeState::kHoming) return go(all_homed ? NodeState::kReady : NodeState::kPreop);
      return go(s);
    case NodeCommand::kEnterPreop:
      // PREOP is where the MBCR may be detached: homing is forgotten.
      if (s == NodeState::kPreop || s == NodeState::kReady) return go(NodeState::kPreop);
      if (s == NodeState::kHoming) return refuse(code::kBusy);
      if (s == NodeState::kEnabled) return refuse(code::kWrongState);
      return refuse(code::kFaultActive);
    case NodeCommand::kReset:
      if (s == NodeState::kEnabled) return refuse(code::kWrongState);
      if (s == NodeState::kHoming) return refuse(code::kBusy);
      return go(NodeState::kPreop);
    case NodeCommand::kClearFaults:
      if (s == NodeState::kFault) return go(all_homed ? NodeState::kReady : NodeState::kPreop);
      return go(s);  // nothing latched: a no-op, not an error
    case NodeCommand::kEstopRelease:
      break;
  }
  return refuse(code::kUnknownCommand);
}

uint8_t motion_refusal(NodeState s) {
  switch (s) {
    case NodeState::kEnabled:
      return code::kOk;
    case NodeState::kPreop:
      return code::kNotHomed;
    case NodeState::kHoming:
      return code::kBusy;
    case NodeState::kFault:
      return code::kFaultActive;
    case NodeState::kEstop:
      return code::kEstopActive;
    case NodeState::kBoot:
    case NodeState::kReady:
      break;
  }
  return code::kWrongState;
}

uint8_t homing_refusal(NodeState s) {
  switch (s) {
    case NodeState::kPreop:
    case NodeState::kReady:
      return code::kOk;
    case NodeState::kHoming:
      return code::kBusy;
    case NodeState::kFault:
      return code::kFaultActive;
    case NodeState::kEstop:
      return code::kEstopActive;
    case NodeState::kBoot:
    case NodeState::kEnabled:
      break;
  }
  return code::kWrongState;
}

bool state_powers_drives(NodeState s) {
  return s == NodeState::kHoming || s == NodeState::kReady || s == NodeState::kEnabled ||
         s == NodeState::kFault;
}

}  // namespace turbot::core
