// Access to the flat runtime-parameter array (protocol/parameters.toml,
// generated into turbot_params.h): defaults and the one range check every
// writer uses (PARAM_REQUEST WRITE, the parameter store's load), so a value
// outside [min, max] can enter by no path.
#pragma once

#include <cstdint>

#include "turbot_params.h"

namespace turbot::core {

// Every parameter to its table default.
void load_defaults(float (&values)[params::kCount]);

// 0 when value may be stored at index; OUT_OF_RANGE when it is NaN, infinite,
// outside [min, max], or not one of the integers of an enumerated parameter
// (backlash_mode); PARAM_UNKNOWN for an index outside the table.
uint8_t check_param(int index, float value);

// True when every value passes check_param (a whole set, e.g. before a save).
bool check_all(const float (&values)[params::kCount]);

// The read-only identity value of a wire id (params::kIdentity: firmware
// version, profile and parameter-table digests), compiled in: true with *value
// set when id is one, else false and *value untouched. Identity values live
// outside the parameter array and the store, so nothing at run time (a WRITE,
// a LOAD of a set written by another firmware) can change them.
bool identity_value(uint16_t id, float* value);

}  // namespace turbot::core
