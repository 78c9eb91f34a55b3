// Cost of the CiA 402 cycle: one backend read + write through the in-process
// bus (the simulated drives and the arm physics answer inside the calls, so
// this is an upper bound of the backend's own cost), a full supervisor tick
// through CANopen, and the frame codecs alone.
#include <benchmark/benchmark.h>

#include "freewrist/hal/cia402/can_bits.hpp"
#include "freewrist/hal/cia402/canopen.hpp"
#include "freewrist/sim/cia402_session.hpp"
#include "freewrist/hal/cia402/socketcan_transport.hpp"

namespace freewrist {
namespace {

// counting_bits: the simulated buses charge every frame its exact stuffed
// length (Cia402SimStack's default, the bus plan's accounting); false: the
// bus as before that accounting, to compare the backend and the rig alone.
void BM_Cia402ReadWriteWithRig(benchmark::State& st) {
  Cia402SimSession session;
  if (st.range(0) == 0)
    for (int b = 0; b < 2; ++b) session.bus(b).set_bit_timing(0, session.backend().config().sync_period_s());
  Cia402Backend& backend = session.backend();
  if (backend.configure() != HalStatus::kOk || backend.activate() != HalStatus::kOk) {
    st.SkipWithError(backend.error_message());
    return;
  }
  JointState state;
  JointCommand command;
  command.tau_active << 0.0, 3.7, 0.0;
  long long k = 0;
  for (auto _ : st) {
    ++k;
    backend.read(k * 1e-3, state);
    backend.write(k * 1e-3, command);
    session.rig().finish_period();
  }
  if (backend.lifecycle_state() != LifecycleState::kActive) st.SkipWithError(backend.error_message());
}
BENCHMARK(BM_Cia402ReadWriteWithRig)->ArgName("counting_bits")->Arg(1)->Arg(0);

void BM_Cia402SupervisorTick(benchmark::State& st) {
  Cia402SimSession session;
  if (st.range(0) == 0)
    for (int b = 0; b < 2; ++b) session.bus(b).set_bit_timing(0, session.backend().config().sync_period_s());
  if (session.enable() != CommandStatus::kAccepted) {
    st.SkipWithError(session.backend().error_message());
    return;
  }
  for (auto _ : st) benchmark::DoNotOptimize(session.tick());
  if (session.supervisor().mode() == Mode::kFault) st.SkipWithError(session.backend().error_message());
}
BENCHMARK(BM_Cia402SupervisorTick)->ArgName("counting_bits")->Arg(1)->Arg(0);

void BM_CanFrameExactBits(benchmark::State& st) {
  CanFrame f;
  f.id = 0x181;
  f.dlc = 8;
  std::uint32_t k = 0, sink = 0;
  for (auto _ : st) {
    put_u32(&f.data[0], k++ * 2654435761u);
    sink += static_cast<std::uint32_t>(canbits::exact_bits(f));
    benchmark::DoNotOptimize(sink);
  }
}
BENCHMARK(BM_CanFrameExactBits);

void BM_CanopenCodecs(benchmark::State& st) {
  canopen::Emergency e;
  canopen::SdoMessage m;
  char text[160];
  std::uint32_t sink = 0;
  for (auto _ : st) {
    const CanFrame sdo = canopen::sdo_upload_response(3, 0x6041, 0, 0x0237, 2);
    canopen::decode_sdo_response(sdo, m);
    const struct can_frame raw = to_socketcan(sdo);
    const CanFrame back = from_socketcan(raw);
    canopen::decode_emcy(canopen::emcy_frame(canopen::Emergency{2, 0x2310, 0x03, {0, 0, 0, 0, 0}}), e);
    sink += m.value + back.data[4] + static_cast<std::uint32_t>(canopen::decode_statusword(get_u16(&back.data[4])));
    benchmark::DoNotOptimize(sink);
  }
  canopen::format_emcy(e, text, sizeof(text));
}
BENCHMARK(BM_CanopenCodecs);

void BM_EmcyFormat(benchmark::State& st) {
  const canopen::Emergency e{2, 0x2310, 0x03, {0, 0, 0, 0, 0}};
  char text[160];
  for (auto _ : st) benchmark::DoNotOptimize(canopen::format_emcy(e, text, sizeof(text)));
}
BENCHMARK(BM_EmcyFormat);

}  // namespace
}  // namespace freewrist

BENCHMARK_MAIN();
