#include "uni_nav/joystick.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

namespace uni_nav {
namespace {

std::vector<uint8_t> encode(uint32_t time, int16_t value, uint8_t type, uint8_t number) {
  std::vector<uint8_t> b(8);
  std::memcpy(b.data(), &time, 4);
  std::memcpy(b.data() + 4, &value, 2);
  b[6] = type;
  b[7] = number;
  return b;
}

TEST(JsEventDecoder, DecodesRecordsSplitAcrossReads) {
  std::vector<uint8_t> stream;
  for (int i = 0; i < 3; ++i) {
    auto r = encode(1000 + i, static_cast<int16_t>(-100 * i), JsEvent::kAxis, static_cast<uint8_t>(i));
    stream.insert(stream.end(), r.begin(), r.end());
  }
  JsEventDecoder d;
  auto a = d.feed(stream.data(), 5);
  EXPECT_TRUE(a.empty());
  EXPECT_EQ(d.pending(), 5u);
  auto b = d.feed(stream.data() + 5, 14);  // completes record 0 and 1, 3 bytes of record 2
  ASSERT_EQ(b.size(), 2u);
  EXPECT_EQ(b[0].time_ms, 1000u);
  EXPECT_EQ(b[1].value, -100);
  EXPECT_EQ(b[1].number, 1);
  auto c = d.feed(stream.data() + 19, 5);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].value, -200);
  EXPECT_EQ(c[0].type, JsEvent::kAxis);
  EXPECT_EQ(d.pending(), 0u);
}

TEST(JoystickState, AxesInvalidUntilTheirFirstEvent) {
  JoystickState s;
  s.setCounts(4, 6);
  ASSERT_EQ(s.axes().size(), 4u);
  for (float a : s.axes()) EXPECT_TRUE(std::isnan(a));
  EXPECT_FALSE(s.hasState());
  s.apply(JsEvent{0, 0, JsEvent::kAxis | JsEvent::kInit, 1});
  EXPECT_TRUE(std::isnan(s.axes()[0]));
  EXPECT_EQ(s.axes()[1], 0.0f);
  EXPECT_TRUE(s.hasState());
}

TEST(JoystickState, ButtonsAndAxesFollowTheirEvents) {
  JoystickState s(JoystickOptions{0.0});
  EXPECT_TRUE(s.apply(JsEvent{5, 1, JsEvent::kButton, 5}));
  ASSERT_EQ(s.buttons().size(), 6u);
  EXPECT_EQ(s.buttons()[5], 1);
  EXPECT_EQ(s.buttons()[0], 0);
  s.apply(JsEvent{6, 0, JsEvent::kButton, 5});
  EXPECT_EQ(s.buttons()[5], 0);
  // Kernel: stick up is negative; ROS: up is +1.
  s.apply(JsEvent{7, -32767, JsEvent::kAxis, 1});
  EXPECT_FLOAT_EQ(s.axes()[1], 1.0f);
  s.apply(JsEvent{8, -32768, JsEvent::kAxis, 1});
  EXPECT_FLOAT_EQ(s.axes()[1], 1.0f);
  s.apply(JsEvent{9, 16384, JsEvent::kAxis, 0});
  EXPECT_NEAR(s.axes()[0], -0.5, 1e-4);
  EXPECT_FALSE(s.apply(JsEvent{9, 1, 0x04, 0}));
  s.reset();
  EXPECT_TRUE(s.axes().empty());
  EXPECT_FALSE(s.hasState());
}

TEST(JoystickState, DeadzoneRescalesLikeTheJoyDriver) {
  EXPECT_EQ(JoystickState::scaleAxis(-1000, 0.05), 0.0f);
  EXPECT_FLOAT_EQ(JoystickState::scaleAxis(-32767, 0.05), 1.0f);
  EXPECT_NEAR(JoystickState::scaleAxis(-static_cast<int16_t>(0.525 * 32767), 0.05), 0.5, 1e-4);
}

}  // namespace
}  // namespace uni_nav
