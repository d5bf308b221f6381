#include "s2d/platform/mailbox.hpp"

#include <gtest/gtest.h>

namespace s2d::platform {
namespace {

struct Plan {
  int sequence = 0;
  double x = 0.0;
};

TEST(Mailbox, EmptyUntilFirstWrite) {
  Mailbox<Plan> box;
  EXPECT_FALSE(box.refresh());
  EXPECT_FALSE(box.has_value());
}

TEST(Mailbox, ReaderTakesTheNewestValueOnce) {
  Mailbox<Plan> box;
  box.write({1, 1.5});
  ASSERT_TRUE(box.refresh());
  EXPECT_TRUE(box.has_value());
  EXPECT_EQ(box.value().sequence, 1);
  EXPECT_FALSE(box.refresh());           // nothing newer
  EXPECT_EQ(box.value().sequence, 1);    // the last value stays readable
}

TEST(Mailbox, UnreadValuesAreOverwrittenAndCounted) {
  Mailbox<Plan> box;
  box.write({1, 0.0});
  box.write({2, 0.0});
  box.write({3, 0.0});
  ASSERT_TRUE(box.refresh());
  EXPECT_EQ(box.value().sequence, 3);
  EXPECT_EQ(box.overwritten(), 2u);
  EXPECT_EQ(box.writes(), 3u);
  EXPECT_EQ(box.reads(), 1u);
}

TEST(Mailbox, ValueIsStableWhileTheWriterGoesOn) {
  Mailbox<Plan> box;
  box.write({1, 0.0});
  ASSERT_TRUE(box.refresh());
  const Plan* held = &box.value();
  for (int i = 2; i < 10; ++i) box.write_with([i](Plan& p) noexcept { p.sequence = i; });
  EXPECT_EQ(held->sequence, 1);  // the writer never touches the reader's slot
  ASSERT_TRUE(box.refresh());
  EXPECT_EQ(box.value().sequence, 9);
}

}  // namespace
}  // namespace s2d::platform
