#include "core/params_access.h"

#include <cmath>

#include "core/codes.h"
#include "turbot_profile.h"

namespace turbot::core {

void load_defaults(float (&values)[params::kCount]) {
  for (int i = 0; i < params::kCount; ++i) values[i] = params::kTable[i].default_value;
}

uint8_t check_param(int index, float value) {
  if (index < 0 || index >= params::kCount) return code::kParamUnknown;
  if (!std::isfinite(value)) return code::kOutOfRange;
  const params::Info& info = params::kTable[index];
  if (value < info.min || value > info.max) return code::kOutOfRange;
  // backlash_mode selects a model (0 off, 1 sign, 2 smooth): 1.5 is no model.
  if (index >= params::kBacklashMode && index < params::kBacklashMode + profile::kJointCount &&
      std::nearbyint(value) != value) {
    return code::kOutOfRange;
  }
  return code::kOk;
}

bool check_all(const float (&values)[params::kCount]) {
  for (int i = 0; i < params::kCount; ++i) {
    if (check_param(i, values[i]) != code::kOk) return false;
  }
  return true;
}

bool identity_value(uint16_t id, float* value) {
  const int i = params::identity_index_of(id);
  if (i < 0) return false;
  *value = params::kIdentity[i].value;
  return true;
}

}  // namespace turbot::core
