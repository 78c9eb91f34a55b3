// Runs only against a real (or virtual) CAN interface: built into its own
// executable, registered in ctest only when FREEWRIST_TEST_CAN_INTERFACE is
// set at configure time (e.g. vcan0; see docs/cia402.md). Never skipped: where
// there is no interface, it is not part of the suite at all.
#include <gtest/gtest.h>

#include <cstdlib>
#include <initializer_list>

#include "freewrist/hal/cia402/socketcan_transport.hpp"

namespace freewrist {
namespace {

CanFrame make(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
  CanFrame f;
  f.id = id;
  f.dlc = static_cast<std::uint8_t>(bytes.size());
  std::size_t i = 0;
  for (std::uint8_t b : bytes) f.data[i++] = b;
  return f;
}

TEST(Cia402SocketCan, FramesCrossARealInterface) {
  const char* name = std::getenv("FREEWRIST_TEST_CAN_INTERFACE");
  ASSERT_NE(name, nullptr) << "set FREEWRIST_TEST_CAN_INTERFACE (e.g. vcan0) to run this test";
  SocketCanTransport a(name), b(name);
  const CanFrame f = make(0x123, {1, 2, 3, 4});
  ASSERT_EQ(a.send(f), CanStatus::kOk);
  ASSERT_EQ(b.wait_readable(0.5), CanStatus::kOk);
  CanFrame got;
  ASSERT_EQ(b.receive(got), CanStatus::kOk);
  EXPECT_EQ(got, f);
  EXPECT_EQ(b.receive(got), CanStatus::kEmpty);
}

}  // namespace
}  // namespace freewrist
