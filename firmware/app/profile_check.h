// `--profile FILE`: the actuation profile is compiled in (generated from
// protocol/turbot_profile.toml), so a profile file given at run time cannot
// change it; it can only be checked. The file must be in the same TOML format
// and hold exactly the same values, or the process refuses to start and names
// the first difference: running with other physical parameters than the ones
// an operator believes are loaded is how a robot gets hurt.
#pragma once

#include <cstddef>

namespace turbot::app {

// True if the file's values equal the built-in profile. Otherwise false with
// one line in err (parse error with its line number, unknown or missing key,
// or differing value).
bool check_profile_file(const char* path, char* err, size_t err_size);

// The same check on text already in memory (for tests).
bool check_profile_text(const char* text, size_t len, char* err, size_t err_size);

}  // namespace turbot::app
