// Helpers over the generated cantools codec (turbot_can.h): identifiers for
// this node and telemetry values saturated to their DBC signal range.
// Nothing here knows a layout: ranges come from the generated encode /
// decode / is_in_range functions, so the DBC stays the only source.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>

#include "turbot_can.h"

namespace turbot::core {

// DBC identifiers are written for node 1: (function << 6) | 1.
inline constexpr uint32_t function_of(uint32_t dbc_frame_id) { return dbc_frame_id >> 6; }
inline constexpr uint32_t frame_id(uint32_t dbc_frame_id, uint8_t node_id) {
  return (dbc_frame_id & ~0x3Fu) | node_id;
}

// Raw value of a telemetry signal, saturated to the signal's range (a value
// beyond it is sent as the nearest end, never wrapped into garbage; NaN
// becomes 0). Encoding through the generated function would be undefined
// behaviour for a float beyond the raw type, hence the clamp first; a value
// inside the type but outside the DBC range is walked back to the range
// boundary by bisection on is_in_range (rare: only while saturated).
template <typename Raw>
Raw encode_saturated(float value, Raw (*encode)(float), float (*decode)(Raw),
                     bool (*in_range)(Raw)) {
  if (std::isnan(value)) value = 0.0f;
  const float type_max = 0.999f * decode(std::numeric_limits<Raw>::max());
  const float type_min = 0.999f * decode(std::numeric_limits<Raw>::min());
  if (value > type_max) value = type_max;
  if (value < type_min) value = type_min;
  Raw raw = encode(value);
  if (in_range(raw)) return raw;
  // Bisect between 0 (in range for every signal we saturate) and raw.
  int64_t inside = 0;
  int64_t outside = static_cast<int64_t>(raw);
  while (outside - inside > 1 || inside - outside > 1) {
    const int64_t mid = inside + (outside - inside) / 2;
    if (in_range(static_cast<Raw>(mid))) {
      inside = mid;
    } else {
      outside = mid;
    }
  }
  return static_cast<Raw>(inside);
}

}  // namespace turbot::core
