// Pot/encoder consistency monitor: distance and latency of the dVRK-style trip.
#include <cmath>

#include "check.h"
#include "core/codes.h"
#include "core/pot_monitor.h"

using turbot::core::PotEncoderMonitor;
namespace code = turbot::core::code;
namespace prof = turbot::profile;

int main() {
  PotEncoderMonitor m;
  // Defaults are the profile's (0.1 mm on the backbones, 0.5 mm on the
  // insertion stage, for longer than 10 ms).
  for (int j = 0; j < 10; ++j) CHECK_NEAR(m.trip_mm(j), prof::kJoint[j].pot_encoder_trip_mm, 0.0);
  CHECK_NEAR(m.trip_mm(0), 0.1, 1e-7);
  CHECK_NEAR(m.trip_mm(9), 0.5, 1e-7);
  for (int i = 0; i < 30; ++i) CHECK_EQ(m.tick(9, 10.4f, 10.0f, 1e-3f), code::kOk);
  m.reset(9);
  CHECK_NEAR(m.latency_s(), prof::kHomingPotEncoderTripLatencyMs * 1e-3, 1e-9);

  // Within the distance: never trips, however long.
  for (int i = 0; i < 1000; ++i) CHECK_EQ(m.tick(0, 1.05f, 1.0f, 1e-3f), code::kOk);
  CHECK(m.ok(0));
  CHECK(!m.tripped(0));
  CHECK_NEAR(m.error_mm(0), 0.05f, 1e-6);

  // Over the distance: ten 1 ms ticks = exactly the latency, still OK; the
  // eleventh is longer than the latency and trips.
  for (int i = 0; i < 10; ++i) {
    CHECK_EQ(m.tick(1, 2.2f, 2.0f, 1e-3f), code::kOk);
    CHECK(!m.ok(1));
  }
  CHECK_EQ(m.tick(1, 2.2f, 2.0f, 1e-3f), code::kPotEncoderMismatch);
  CHECK(m.tripped(1));
  // Stays tripped while the disagreement lasts; the other joints are unaffected.
  CHECK_EQ(m.tick(1, 2.2f, 2.0f, 1e-3f), code::kPotEncoderMismatch);
  CHECK(m.ok(0));
  CHECK(!m.tripped(0));

  // A spike shorter than the latency does not trip, and the timer restarts.
  PotEncoderMonitor s;
  for (int i = 0; i < 9; ++i) CHECK_EQ(s.tick(2, -0.5f, 0.0f, 1e-3f), code::kOk);
  CHECK_EQ(s.tick(2, 0.0f, 0.0f, 1e-3f), code::kOk);
  for (int i = 0; i < 10; ++i) CHECK_EQ(s.tick(2, -0.5f, 0.0f, 1e-3f), code::kOk);
  CHECK_EQ(s.tick(2, -0.5f, 0.0f, 1e-3f), code::kPotEncoderMismatch);  // negative side too

  // Exactly at the distance is consistent; just beyond is not.
  PotEncoderMonitor e;
  for (int i = 0; i < 50; ++i) CHECK_EQ(e.tick(3, 0.1f, 0.0f, 1e-3f), code::kOk);
  CHECK(e.ok(3));
  for (int i = 0; i < 11; ++i) e.tick(3, 0.1002f, 0.0f, 1e-3f);
  CHECK(e.tripped(3));

  // Fail safe: NaN pot (or encoder) counts as disagreement.
  PotEncoderMonitor n;
  for (int i = 0; i < 10; ++i) CHECK_EQ(n.tick(4, NAN, 0.0f, 1e-3f), code::kOk);
  CHECK_EQ(n.tick(4, NAN, 0.0f, 1e-3f), code::kPotEncoderMismatch);
  for (int i = 0; i < 10; ++i) n.tick(5, 0.0f, INFINITY, 1e-3f);
  CHECK_EQ(n.tick(5, 0.0f, INFINITY, 1e-3f), code::kPotEncoderMismatch);

  // Reset clears one joint or all.
  n.reset(4);
  CHECK(!n.tripped(4));
  CHECK(n.tripped(5));
  n.reset();
  CHECK(!n.tripped(5));
  CHECK(n.ok(5));

  // Bad joint index: refused, no state touched.
  CHECK_EQ(m.tick(-1, 0.0f, 0.0f, 1e-3f), code::kBadJoint);
  CHECK_EQ(m.tick(10, 0.0f, 0.0f, 1e-3f), code::kBadJoint);
  CHECK(!m.ok(10));

  // A custom monitor (e.g. a coarser insertion check) uses its own numbers.
  PotEncoderMonitor c(1.0f, 0.005f);
  for (int i = 0; i < 5; ++i) CHECK_EQ(c.tick(9, 1.5f, 0.0f, 1e-3f), code::kOk);
  CHECK_EQ(c.tick(9, 1.5f, 0.0f, 1e-3f), code::kPotEncoderMismatch);
  return check::finish("test_core_pot_monitor");
}
