// printf and friends for the target images, without the heap.
//
// Why not newlib's: its stdio allocates the stdout buffer on first use
// (__smakebuf_r -> _malloc_r) and its float conversion allocates big-integer
// blocks (_dtoa_r -> Balloc -> _calloc_r). The target images ban every heap
// symbol at link time (target_no_heap.cmake), so the C library's printf would
// not link. These definitions take the place of newlib's (the linker only
// pulls an archive member for a symbol nobody defined) and cover what the
// test harness and benches use: flags "-+ 0#", width and precision (also *),
// length hh h l ll z j t L, conversions d i u o x X c s p f F e E g G %.
//
// Floating point is exact to about 16 significant digits (the scaling runs in
// double), which is more than any diagnostic line needs; printf("%.9g") of a
// float is exact. Beyond 17 significant digits it prints zeros, and an exact
// decimal tie rounds away from zero ("%.0f" of 0.5 is "1"; glibc rounds the
// binary value to even: "0"). tests/embedded/test_m4_printf.py compares it
// with Python's (= C's) formatting on thousands of cases.
#include <cstdarg>
#include <cstddef>
#include <cstdint>
#include <cstdio>

#include "runtime/semihosting.h"

namespace {

// Where formatted characters go: a bounded buffer (snprintf) or the console.
struct Sink {
  char* buf = nullptr;  // null: console
  size_t cap = 0;       // bytes available in buf, terminator included
  size_t count = 0;     // characters produced (also beyond cap, as C says)
};

// Console line buffer: one semihosting call per line, not per character.
char g_line[128];
size_t g_line_len = 0;

void console_flush() {
  turbot::target::semihost::write_stdout(g_line, g_line_len);
  g_line_len = 0;
}

void console_put(char c) {
  g_line[g_line_len++] = c;
  if (c == '\n' || g_line_len == sizeof g_line) console_flush();
}

void put(Sink& s, char c) {
  if (s.buf == nullptr) {
    console_put(c);
  } else if (s.count + 1 < s.cap) {
    s.buf[s.count] = c;
  }
  ++s.count;
}

void put_n(Sink& s, char c, int n) {
  for (int i = 0; i < n; ++i) put(s, c);
}

struct Spec {
  bool left = false;
  bool plus = false;
  bool space = false;
  bool zero = false;
  bool alt = false;
  int width = 0;
  int prec = -1;  // -1: not given
};

// Emit sign/prefix, digits, with width and zero padding (integers and floats).
void emit_number(Sink& s, const Spec& sp, const char* prefix, const char* body, int body_len,
                 bool zero_ok) {
  int prefix_len = 0;
  while (prefix[prefix_len] != '\0') ++prefix_len;
  const int pad = sp.width - prefix_len - body_len;
  if (!sp.left && !(sp.zero && zero_ok)) put_n(s, ' ', pad);
  for (int i = 0; i < prefix_len; ++i) put(s, prefix[i]);
  if (!sp.left && sp.zero && zero_ok) put_n(s, '0', pad);
  for (int i = 0; i < body_len; ++i) put(s, body[i]);
  if (sp.left) put_n(s, ' ', pad);
}

void format_integer(Sink& s, const Spec& sp, uint64_t mag, bool negative, unsigned base, bool upper,
                    bool is_signed, bool pointer) {
  char digits[24];
  int n = 0;
  const char* set = upper ? "0123456789ABCDEF" : "0123456789abcdef";
  while (mag != 0) {
    digits[n++] = set[mag % base];
    mag /= base;
  }
  // Precision is the minimum digit count; "%.0d" of 0 prints no digit.
  const int min_digits = sp.prec < 0 ? 1 : sp.prec;
  char body[48];
  int len = 0;
  int zeros = min_digits - n;
  if (base == 8 && sp.alt && zeros <= 0 && (n == 0 || digits[n - 1] != '0')) zeros = 1;
  for (int i = 0; i < zeros && len < 40; ++i) body[len++] = '0';
  for (int i = n - 1; i >= 0; --i) body[len++] = digits[i];
  const char* prefix = "";
  if (is_signed) {
    prefix = negative ? "-" : sp.plus ? "+" : sp.space ? " " : "";
  } else if ((sp.alt && base == 16 && n > 0) || pointer) {
    prefix = upper ? "0X" : "0x";
  }
  emit_number(s, sp, prefix, body, len, sp.prec < 0);
}

// value = 0.d1d2d3... x 10^exp10 after rounding to `count` significant digits
// (count <= 40). v must be finite and > 0.
struct Digits {
  char d[40];
  int count = 0;
  int exp10 = 0;  // value = d[0].d[1]d[2]... x 10^exp10
};

void decimal_digits(double v, int count, Digits& out) {
  static const double kPow[] = {1e1, 1e2, 1e4, 1e8, 1e16, 1e32, 1e64, 1e128, 1e256};
  int e = 0;
  // Bring v into [1e16, 1e17) (17 significant digits as an integer) by the
  // binary decomposition of its decimal exponent: at most 9 steps each way.
  for (int i = 8; i >= 0; --i) {
    if (v / kPow[i] >= 1e16) {
      v /= kPow[i];
      e += 1 << i;
    }
  }
  for (int i = 8; i >= 0; --i) {
    if (v * kPow[i] < 1e17) {
      v *= kPow[i];
      e -= 1 << i;
    }
  }
  uint64_t m = static_cast<uint64_t>(v + 0.5);
  if (m >= 100000000000000000ull) {
    m /= 10;
    ++e;
  }
  char all[17];
  for (int i = 16; i >= 0; --i) {
    all[i] = static_cast<char>('0' + m % 10);
    m /= 10;
  }
  out.exp10 = e + 16;
  if (count > 40) count = 40;
  if (count < 1) count = 1;
  out.count = count;
  for (int i = 0; i < count; ++i) out.d[i] = i < 17 ? all[i] : '0';
  // Round half up at the first dropped digit.
  if (count < 17 && all[count] >= '5') {
    int i = count - 1;
    while (i >= 0 && out.d[i] == '9') out.d[i--] = '0';
    if (i >= 0) {
      ++out.d[i];
    } else {
      for (int k = count - 1; k > 0; --k) out.d[k] = out.d[k - 1];
      out.d[0] = '1';
      ++out.exp10;
    }
  }
}

void format_float(Sink& s, Spec sp, double v, char conv) {
  const bool upper = conv == 'F' || conv == 'E' || conv == 'G';
  const bool negative = v < 0.0 || (v == 0.0 && 1.0 / v < 0.0);
  if (negative) v = -v;
  const char* sign = negative ? "-" : sp.plus ? "+" : sp.space ? " " : "";
  if (v != v || v > 1.7976931348623157e308) {
    const char* text = v != v ? (upper ? "NAN" : "nan") : (upper ? "INF" : "inf");
    emit_number(s, sp, sign, text, 3, false);
    return;
  }
  if (sp.prec < 0) sp.prec = 6;
  if (sp.prec > 30) sp.prec = 30;  // beyond double's digits: zeros anyway

  // Room for the longest %f: 309 integer digits of DBL_MAX, the point and 30
  // decimals.
  char body[352];
  int len = 0;
  char lower = static_cast<char>(conv | 0x20);
  bool strip = false;  // %g drops trailing zeros unless '#'
  Digits dg;
  int prec = sp.prec;
  if (lower == 'g') {
    const int p = prec == 0 ? 1 : prec;
    int x = 0;
    if (v != 0.0) {
      decimal_digits(v, p, dg);
      x = dg.exp10;
    }
    if (p > x && x >= -4) {
      lower = 'f';
      prec = p - 1 - x;
    } else {
      lower = 'e';
      prec = p - 1;
    }
    strip = !sp.alt;
  }
  if (lower == 'e') {
    int exp10 = 0;
    if (v == 0.0) {
      dg.count = prec + 1;
      for (int i = 0; i < dg.count && i < 40; ++i) dg.d[i] = '0';
    } else {
      decimal_digits(v, prec + 1, dg);
      exp10 = dg.exp10;
    }
    body[len++] = dg.d[0];
    if (prec > 0 || sp.alt) body[len++] = '.';
    for (int i = 1; i <= prec && i < dg.count; ++i) body[len++] = dg.d[i];
    if (strip) {
      while (len > 1 && body[len - 1] == '0') --len;
      if (body[len - 1] == '.') --len;
    }
    body[len++] = upper ? 'E' : 'e';
    body[len++] = exp10 < 0 ? '-' : '+';
    int ae = exp10 < 0 ? -exp10 : exp10;
    char ed[4];
    int en = 0;
    do {
      ed[en++] = static_cast<char>('0' + ae % 10);
      ae /= 10;
    } while (ae != 0);
    if (en < 2) ed[en++] = '0';
    while (en > 0) body[len++] = ed[--en];
  } else {
    // %f: integer digits, then prec fraction digits.
    int int_digits = 1;  // digits before the point
    int lead_zeros = 0;  // zeros after the point before the first significant digit
    int sig = 0;
    if (v != 0.0) {
      decimal_digits(v, 17, dg);  // unrounded: the exponent of v itself
      const int e = dg.exp10;
      sig = e + 1 + prec;
      if (sig > 0) {
        // A carry (9.96 -> 10.0) raises exp10 by one: the digits are then
        // "100..." and the missing last one prints as the '0' it is.
        decimal_digits(v, sig, dg);
      } else if (sig == 0) {
        // Only the rounding digit: 0.000..0 or 0.000..1.
        if (dg.d[0] >= '5') {
          dg.d[0] = '1';
          dg.exp10 = -prec;
          dg.count = 1;
        } else {
          dg.count = 0;
        }
      } else {
        dg.count = 0;
      }
    }
    if (v == 0.0 || dg.count == 0) {
      body[len++] = '0';
      if (prec > 0 || sp.alt) body[len++] = '.';
      for (int i = 0; i < prec; ++i) body[len++] = '0';
    } else {
      if (dg.exp10 >= 0) {
        int_digits = dg.exp10 + 1;
      } else {
        int_digits = 0;
        lead_zeros = -dg.exp10 - 1;
      }
      int k = 0;  // index into dg.d
      if (int_digits == 0) {
        body[len++] = '0';
      } else {
        for (int i = 0; i < int_digits; ++i) body[len++] = k < dg.count ? dg.d[k++] : '0';
      }
      if (prec > 0 || sp.alt) body[len++] = '.';
      for (int i = 0; i < prec; ++i) {
        if (i < lead_zeros) {
          body[len++] = '0';
        } else {
          body[len++] = k < dg.count ? dg.d[k++] : '0';
        }
      }
    }
    if (strip) {
      bool has_point = false;
      for (int i = 0; i < len; ++i) has_point = has_point || body[i] == '.';
      if (has_point) {
        while (body[len - 1] == '0') --len;
        if (body[len - 1] == '.') --len;
      }
    }
  }
  emit_number(s, sp, sign, body, len, true);
}

void format(Sink& s, const char* fmt, va_list ap) {
  for (const char* p = fmt; *p != '\0'; ++p) {
    if (*p != '%') {
      put(s, *p);
      continue;
    }
    ++p;
    Spec sp;
    for (;; ++p) {
      if (*p == '-') {
        sp.left = true;
      } else if (*p == '+') {
        sp.plus = true;
      } else if (*p == ' ') {
        sp.space = true;
      } else if (*p == '0') {
        sp.zero = true;
      } else if (*p == '#') {
        sp.alt = true;
      } else {
        break;
      }
    }
    if (*p == '*') {
      sp.width = va_arg(ap, int);
      if (sp.width < 0) {
        sp.left = true;
        sp.width = -sp.width;
      }
      ++p;
    } else {
      while (*p >= '0' && *p <= '9') sp.width = sp.width * 10 + (*p++ - '0');
    }
    if (*p == '.') {
      ++p;
      sp.prec = 0;
      if (*p == '*') {
        sp.prec = va_arg(ap, int);
        if (sp.prec < 0) sp.prec = -1;
        ++p;
      } else {
        while (*p >= '0' && *p <= '9') sp.prec = sp.prec * 10 + (*p++ - '0');
      }
    }
    int length = 0;  // 0 int, 1 long, 2 long long/intmax, 3 size_t/ptrdiff, -1 short, -2 char
    if (*p == 'h') {
      length = -1;
      if (*++p == 'h') {
        length = -2;
        ++p;
      }
    } else if (*p == 'l') {
      length = 1;
      if (*++p == 'l') {
        length = 2;
        ++p;
      }
    } else if (*p == 'j') {
      length = 2;
      ++p;
    } else if (*p == 'z' || *p == 't') {
      length = 3;
      ++p;
    } else if (*p == 'L') {
      ++p;  // long double is double on this target
    }
    const char conv = *p;
    switch (conv) {
      case 'd':
      case 'i': {
        int64_t v;
        if (length == 2) {
          v = va_arg(ap, long long);
        } else if (length == 1) {
          v = va_arg(ap, long);
        } else if (length == 3) {
          v = va_arg(ap, ptrdiff_t);
        } else {
          v = va_arg(ap, int);
          if (length == -1) v = static_cast<short>(v);
          if (length == -2) v = static_cast<signed char>(v);
        }
        const uint64_t mag = v < 0 ? 0u - static_cast<uint64_t>(v) : static_cast<uint64_t>(v);
        format_integer(s, sp, mag, v < 0, 10, false, true, false);
        break;
      }
      case 'u':
      case 'o':
      case 'x':
      case 'X': {
        uint64_t v;
        if (length == 2) {
          v = va_arg(ap, unsigned long long);
        } else if (length == 1) {
          v = va_arg(ap, unsigned long);
        } else if (length == 3) {
          v = va_arg(ap, size_t);
        } else {
          v = va_arg(ap, unsigned);
          if (length == -1) v = static_cast<unsigned short>(v);
          if (length == -2) v = static_cast<unsigned char>(v);
        }
        const unsigned base = conv == 'u' ? 10 : conv == 'o' ? 8 : 16;
        format_integer(s, sp, v, false, base, conv == 'X', false, false);
        break;
      }
      case 'p':
        format_integer(s, sp, reinterpret_cast<uintptr_t>(va_arg(ap, void*)), false, 16, false,
                       false, true);
        break;
      case 'c': {
        const char c = static_cast<char>(va_arg(ap, int));
        emit_number(s, sp, "", &c, 1, false);
        break;
      }
      case 's': {
        const char* str = va_arg(ap, const char*);
        if (str == nullptr) str = "(null)";
        int n = 0;
        while (str[n] != '\0' && (sp.prec < 0 || n < sp.prec)) ++n;
        emit_number(s, sp, "", str, n, false);
        break;
      }
      case 'f':
      case 'F':
      case 'e':
      case 'E':
      case 'g':
      case 'G':
        format_float(s, sp, va_arg(ap, double), conv);
        break;
      case '%':
        put(s, '%');
        break;
      case '\0':
        return;
      default:  // unknown conversion: show it rather than guess
        put(s, '%');
        put(s, conv);
        break;
    }
  }
}

int bounded(char* buf, size_t cap, const char* fmt, va_list ap) {
  Sink s;
  s.buf = buf;
  s.cap = cap;
  format(s, fmt, ap);
  if (cap > 0) buf[s.count < cap ? s.count : cap - 1] = '\0';
  return static_cast<int>(s.count);
}

}  // namespace

extern "C" {

int vprintf(const char* fmt, va_list ap) {
  Sink s;
  format(s, fmt, ap);
  return static_cast<int>(s.count);
}

int printf(const char* fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  const int n = vprintf(fmt, ap);
  va_end(ap);
  return n;
}

int vsnprintf(char* buf, size_t cap, const char* fmt, va_list ap) {
  return bounded(buf, cap, fmt, ap);
}

int snprintf(char* buf, size_t cap, const char* fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  const int n = bounded(buf, cap, fmt, ap);
  va_end(ap);
  return n;
}

int vsprintf(char* buf, const char* fmt, va_list ap) {
  return bounded(buf, static_cast<size_t>(-1) / 2, fmt, ap);
}

int sprintf(char* buf, const char* fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  const int n = vsprintf(buf, fmt, ap);
  va_end(ap);
  return n;
}

int putchar(int c) {
  console_put(static_cast<char>(c));
  return c & 0xFF;
}

int puts(const char* str) {
  while (*str != '\0') console_put(*str++);
  console_put('\n');
  return 1;
}

// Everything printed so far reaches the host (called before exit).
void turbot_console_flush(void) { console_flush(); }

}  // extern "C"
