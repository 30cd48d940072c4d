#include "app/profile_check.h"

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "turbot_profile_table.h"

namespace turbot::app {
namespace {

struct Value {
  std::string key;
  char type = 'n';  // as profile_table::Row
  double number = 0.0;
  std::string text;
  int line = 0;
};

// A small TOML reader, enough for the profile's subset: [tables], dotted
// tables, bare keys, numbers, booleans, basic and literal strings, arrays
// (over several lines, nested). Anything else is an error, not a guess.
class Reader {
 public:
  Reader(const char* text, size_t len) : p_(text), end_(text + len) {}

  bool parse(std::vector<Value>& out, char* err, size_t err_size) {
    std::string table;
    while (skip_blank_lines(), p_ < end_) {
      if (*p_ == '[') {
        if (p_ + 1 < end_ && p_[1] == '[')
          return fail(err, err_size, "arrays of tables are not part of the profile format");
        ++p_;
        skip_spaces();
        std::string name;
        if (!read_key(name)) return fail(err, err_size, "bad table name");
        skip_spaces();
        if (p_ >= end_ || *p_ != ']') return fail(err, err_size, "missing ']'");
        ++p_;
        table = name;
        if (!end_of_line()) return fail(err, err_size, "text after a table header");
        continue;
      }
      std::string key;
      if (!read_key(key)) return fail(err, err_size, "expected 'key = value'");
      skip_spaces();
      if (p_ >= end_ || *p_ != '=') return fail(err, err_size, "expected '=' after the key");
      ++p_;
      skip_spaces();
      const std::string full = table.empty() ? key : table + "." + key;
      const int line = line_;
      if (!read_value(full, out, line, err, err_size)) return false;
      if (!end_of_line()) return fail(err, err_size, "text after a value");
    }
    return true;
  }

 private:
  bool fail(char* err, size_t err_size, const char* what) {
    if (!failed_) std::snprintf(err, err_size, "line %d: %s", line_, what);
    failed_ = true;
    return false;
  }
  void skip_spaces() {
    while (p_ < end_ && (*p_ == ' ' || *p_ == '\t')) ++p_;
  }
  void skip_comment() {
    if (p_ < end_ && *p_ == '#') {
      while (p_ < end_ && *p_ != '\n') ++p_;
    }
  }
  // Blank lines and comment lines, and inside arrays any newline.
  void skip_blank_lines() {
    for (;;) {
      skip_spaces();
      skip_comment();
      if (p_ < end_ && (*p_ == '\n' || *p_ == '\r')) {
        if (*p_ == '\n') ++line_;
        ++p_;
        continue;
      }
      return;
    }
  }
  bool end_of_line() {
    skip_spaces();
    skip_comment();
    if (p_ < end_ && *p_ == '\r') ++p_;
    if (p_ >= end_) return true;
    if (*p_ != '\n') return false;
    ++p_;
    ++line_;
    return true;
  }
  static bool bare(char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '-';
  }
  // bare keys, dotted (a.b.c)
  bool read_key(std::string& key) {
    key.clear();
    for (;;) {
      const char* s = p_;
      while (p_ < end_ && bare(*p_)) ++p_;
      if (p_ == s) return false;
      key.append(s, static_cast<size_t>(p_ - s));
      skip_spaces();
      if (p_ < end_ && *p_ == '.') {
        ++p_;
        skip_spaces();
        key.push_back('.');
        continue;
      }
      return true;
    }
  }
  bool read_value(const std::string& key, std::vector<Value>& out, int line, char* err,
                  size_t err_size) {
    if (p_ >= end_) return fail(err, err_size, "missing value");
    Value v;
    v.key = key;
    v.line = line;
    const char c = *p_;
    if (c == '[') {
      ++p_;
      int i = 0;
      for (;;) {
        skip_blank_lines();
        if (p_ < end_ && *p_ == ']') {
          ++p_;
          return true;
        }
        if (!read_value(key + "[" + std::to_string(i) + "]", out, line_, err, err_size)) {
          return false;
        }
        ++i;
        skip_blank_lines();
        if (p_ < end_ && *p_ == ',') {
          ++p_;
          continue;
        }
        skip_blank_lines();
        if (p_ < end_ && *p_ == ']') {
          ++p_;
          return true;
        }
        return fail(err, err_size, "expected ',' or ']' in an array");
      }
    }
    if (c == '"' || c == '\'') {
      ++p_;
      v.type = 's';
      while (p_ < end_ && *p_ != c && *p_ != '\n') {
        if (c == '"' && *p_ == '\\') {
          ++p_;
          if (p_ >= end_) break;
          const char e = *p_++;
          if (e == '"' || e == '\\') {
            v.text.push_back(e);
          } else if (e == 'n') {
            v.text.push_back('\n');
          } else if (e == 't') {
            v.text.push_back('\t');
          } else {
            return fail(err, err_size, "unsupported string escape");
          }
          continue;
        }
        v.text.push_back(*p_++);
      }
      if (p_ >= end_ || *p_ != c) return fail(err, err_size, "unterminated string");
      ++p_;
      out.push_back(v);
      return true;
    }
    if (c == '{') return fail(err, err_size, "inline tables are not part of the profile format");
    const char* s = p_;
    while (p_ < end_ && (bare(*p_) || *p_ == '.' || *p_ == '+')) ++p_;
    std::string word(s, static_cast<size_t>(p_ - s));
    if (word == "true" || word == "false") {
      v.type = 'b';
      v.number = word == "true" ? 1.0 : 0.0;
      out.push_back(v);
      return true;
    }
    // Numbers: decimal integers and floats with '_' separators; no hex,
    // octal, binary, inf or nan (none belong in a physical profile).
    std::string digits;
    for (size_t i = 0; i < word.size(); ++i) {
      if (word[i] == '_') {
        if (i == 0 || i + 1 == word.size()) return fail(err, err_size, "bad number");
        continue;
      }
      digits.push_back(word[i]);
    }
    const bool ok_chars =
        !digits.empty() && digits.find_first_not_of("0123456789+-.eE") == std::string::npos;
    if (!ok_chars) return fail(err, err_size, "value is not a number, boolean, string or array");
    errno = 0;
    char* endp = nullptr;
    v.number = std::strtod(digits.c_str(), &endp);
    if (errno != 0 || endp == nullptr || *endp != '\0') return fail(err, err_size, "bad number");
    v.type = 'n';
    out.push_back(v);
    return true;
  }

  const char* p_;
  const char* end_;
  int line_ = 1;
  bool failed_ = false;
};

const profile_table::Row* find_row(const std::string& key) {
  for (const auto& row : profile_table::kRows) {
    if (key == row.key) return &row;
  }
  return nullptr;
}

// Shortest %g form that reads back as the same double (what TOML would show).
void shortest(double v, char* out, size_t size) {
  for (int digits = 6; digits <= 17; ++digits) {
    std::snprintf(out, size, "%.*g", digits, v);
    if (std::strtod(out, nullptr) == v) return;
  }
}

const char* type_name(char t) {
  return t == 'n' ? "a number" : t == 'b' ? "a boolean" : "a string";
}

}  // namespace

bool check_profile_text(const char* text, size_t len, char* err, size_t err_size) {
  std::vector<Value> values;
  Reader reader(text, len);
  if (!reader.parse(values, err, err_size)) return false;
  std::vector<bool> seen(profile_table::kRowCount, false);
  for (const Value& v : values) {
    const profile_table::Row* row = find_row(v.key);
    if (row == nullptr) {
      std::snprintf(err, err_size, "line %d: %s is not in this build's profile", v.line,
                    v.key.c_str());
      return false;
    }
    const size_t index = static_cast<size_t>(row - profile_table::kRows);
    if (seen[index]) {
      std::snprintf(err, err_size, "line %d: %s given twice", v.line, v.key.c_str());
      return false;
    }
    seen[index] = true;
    if (row->type != v.type) {
      std::snprintf(err, err_size, "line %d: %s is %s, the built-in profile has %s", v.line,
                    v.key.c_str(), type_name(v.type), type_name(row->type));
      return false;
    }
    if (v.type == 's' ? v.text != row->text : v.number != row->number) {
      if (v.type == 's') {
        std::snprintf(err, err_size, "line %d: %s = \"%s\", the built-in profile has \"%s\"",
                      v.line, v.key.c_str(), v.text.c_str(), row->text);
      } else {
        char given[32];
        char built[32];
        shortest(v.number, given, sizeof(given));
        shortest(row->number, built, sizeof(built));
        std::snprintf(err, err_size, "line %d: %s = %s, the built-in profile has %s", v.line,
                      v.key.c_str(), given, built);
      }
      return false;
    }
  }
  for (int i = 0; i < profile_table::kRowCount; ++i) {
    if (!seen[static_cast<size_t>(i)]) {
      std::snprintf(err, err_size, "%s is missing (the built-in profile has it)",
                    profile_table::kRows[i].key);
      return false;
    }
  }
  return true;
}

bool check_profile_file(const char* path, char* err, size_t err_size) {
  std::FILE* f = std::fopen(path, "rb");
  if (f == nullptr) {
    std::snprintf(err, err_size, "cannot read: %s", std::strerror(errno));
    return false;
  }
  std::string text;
  char buf[4096];
  size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof(buf), f)) > 0) text.append(buf, n);
  const bool read_error = std::ferror(f) != 0;
  std::fclose(f);
  if (read_error) {
    std::snprintf(err, err_size, "read error");
    return false;
  }
  return check_profile_text(text.data(), text.size(), err, err_size);
}

}  // namespace turbot::app
