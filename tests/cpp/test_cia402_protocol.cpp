// CANopen frames and the simulated devices' protocol, frame by frame:
// SocketCAN struct can_frame mapping, NMT, SYNC, heartbeat, SDO (expedited
// upload/download, abort), EMCY decoding, PDO mapping, the CiA 402 state
// machine through its controlword and statusword.
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <linux/can.h>
#include <linux/can/error.h>

#include "freewrist/hal/cia402/canopen.hpp"
#include "freewrist/hal/cia402/in_process_bus.hpp"
#include "freewrist/sim/simulated_devices.hpp"
#include "freewrist/hal/cia402/socketcan_transport.hpp"

namespace freewrist {
namespace {

using namespace canopen;

CanFrame make(std::uint32_t id, std::vector<std::uint8_t> bytes) {
  CanFrame f;
  f.id = id;
  f.dlc = static_cast<std::uint8_t>(bytes.size());
  for (std::size_t i = 0; i < bytes.size(); ++i) f.data[i] = bytes[i];
  return f;
}

// ---- SocketCAN --------------------------------------------------------------------------

TEST(Cia402SocketCan, StandardFrameMapsToStructCanFrame) {
  const CanFrame f = make(0x601, {0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0});
  const struct can_frame raw = to_socketcan(f);
  EXPECT_EQ(raw.can_id, 0x601u);
  EXPECT_EQ(raw.can_dlc, 8);
  EXPECT_EQ(raw.data[0], 0x40);
  EXPECT_EQ(raw.data[1], 0x41);
  EXPECT_EQ(raw.data[2], 0x60);
  EXPECT_EQ(from_socketcan(raw), f);
}

TEST(Cia402SocketCan, FlagsExtendedRemoteAndError) {
  CanFrame ext = make(0x1ABCDE0F, {1, 2, 3});
  ext.flags = CanFrame::kExtended;
  struct can_frame raw = to_socketcan(ext);
  EXPECT_EQ(raw.can_id, 0x1ABCDE0Fu | CAN_EFF_FLAG);
  EXPECT_EQ(raw.can_dlc, 3);
  EXPECT_EQ(from_socketcan(raw), ext);

  CanFrame rtr = make(0x701, {});
  rtr.flags = CanFrame::kRemote;
  raw = to_socketcan(rtr);
  EXPECT_EQ(raw.can_id, 0x701u | CAN_RTR_FLAG);
  EXPECT_EQ(from_socketcan(raw), rtr);

  // An 11-bit id never leaks into the 29-bit space.
  raw = to_socketcan(make(0xFFFF, {}));
  EXPECT_EQ(raw.can_id, 0x7FFu);

  // The controller's bus-off error frame.
  struct can_frame err;
  std::memset(&err, 0, sizeof(err));
  err.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  err.can_dlc = CAN_ERR_DLC;
  const CanFrame decoded = from_socketcan(err);
  EXPECT_TRUE(decoded.error());
  EXPECT_TRUE(is_bus_off_error(decoded));
  err.can_id = CAN_ERR_FLAG | CAN_ERR_CRTL;
  EXPECT_FALSE(is_bus_off_error(from_socketcan(err)));
  EXPECT_FALSE(is_bus_off_error(make(CAN_ERR_BUSOFF, {})));  // an ordinary frame with that id

  // The latch: set by bus-off, held by anything else, cleared by the restart frame.
  err.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  const CanFrame bus_off = from_socketcan(err);
  err.can_id = CAN_ERR_FLAG | CAN_ERR_RESTARTED;
  const CanFrame restarted = from_socketcan(err);
  err.can_id = CAN_ERR_FLAG | CAN_ERR_CRTL;
  const CanFrame controller = from_socketcan(err);
  const CanFrame ordinary = make(CAN_ERR_RESTARTED, {});  // an ordinary frame with the restart bit's id
  EXPECT_TRUE(bus_off_after(false, bus_off));
  EXPECT_TRUE(bus_off_after(true, bus_off));
  EXPECT_TRUE(bus_off_after(true, controller));
  EXPECT_TRUE(bus_off_after(true, ordinary));
  EXPECT_FALSE(bus_off_after(true, restarted));
  EXPECT_FALSE(bus_off_after(false, restarted));
  EXPECT_FALSE(bus_off_after(false, controller));
  EXPECT_FALSE(bus_off_after(false, ordinary));
}

TEST(Cia402SocketCan, OpeningAMissingInterfaceIsAConfigErrorNamingIt) {
  try {
    SocketCanTransport transport("fwnocan7");
    FAIL() << "opened a non-existent interface";
  } catch (const ConfigError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("SocketCanTransport.interface 'fwnocan7'"), std::string::npos) << message;
    EXPECT_NE(message.find("ip link set fwnocan7 up type can bitrate"), std::string::npos) << message;
  }
  EXPECT_THROW(SocketCanTransport(""), ConfigError);
  EXPECT_THROW(SocketCanTransport("a-name-far-too-long-for-linux"), ConfigError);
  // lo exists but is no CAN interface: bind fails, still a ConfigError.
  EXPECT_THROW(SocketCanTransport("lo"), ConfigError);
}

// ---- NMT, SYNC, heartbeat ------------------------------------------------------------------

TEST(Cia402Frames, NmtSyncAndHeartbeat) {
  const CanFrame start = nmt_frame(NmtCommand::kStart, 3);
  EXPECT_EQ(start, make(0x000, {0x01, 0x03}));
  EXPECT_EQ(nmt_frame(NmtCommand::kResetCommunication, 0), make(0x000, {0x82, 0x00}));
  NmtCommand command;
  std::uint8_t node = 0;
  ASSERT_TRUE(decode_nmt(make(0x000, {0x80, 0x05}), command, node));
  EXPECT_EQ(command, NmtCommand::kEnterPreOperational);
  EXPECT_EQ(node, 5);
  EXPECT_FALSE(decode_nmt(make(0x000, {0x55, 0x05}), command, node));
  EXPECT_FALSE(decode_nmt(make(0x000, {0x01}), command, node));

  EXPECT_EQ(sync_frame(), make(0x080, {}));

  EXPECT_EQ(heartbeat_frame(2, NmtState::kOperational), make(0x702, {0x05}));
  EXPECT_EQ(heartbeat_frame(2, NmtState::kBootUp), make(0x702, {0x00}));
  NmtState state;
  ASSERT_TRUE(decode_heartbeat(make(0x77F, {0x7F}), node, state));
  EXPECT_EQ(node, 127);
  EXPECT_EQ(state, NmtState::kPreOperational);
  ASSERT_TRUE(decode_heartbeat(make(0x704, {0x84}), node, state));  // toggle bit ignored
  EXPECT_EQ(state, NmtState::kStopped);
  EXPECT_FALSE(decode_heartbeat(make(0x700, {0x05}), node, state));  // node 0 does not exist
  EXPECT_FALSE(decode_heartbeat(make(0x705, {0x05, 0x00}), node, state));
  EXPECT_FALSE(decode_heartbeat(make(0x705, {0x33}), node, state));
}

// ---- SDO -----------------------------------------------------------------------------------

TEST(Cia402Frames, SdoExpeditedDownloadAndUploadBytes) {
  // Write 10 (CST) into 0x6060:00 of node 1: one byte -> command 0x2F.
  EXPECT_EQ(sdo_download_request(1, 0x6060, 0x00, 10, 1), make(0x601, {0x2F, 0x60, 0x60, 0x00, 0x0A, 0, 0, 0}));
  // Two bytes -> 0x2B, four -> 0x23, little-endian.
  EXPECT_EQ(sdo_download_request(2, 0x1017, 0x00, 20, 2), make(0x602, {0x2B, 0x17, 0x10, 0x00, 20, 0, 0, 0}));
  EXPECT_EQ(sdo_download_request(3, 0x1600, 0x01, 0x60400010, 4),
            make(0x603, {0x23, 0x00, 0x16, 0x01, 0x10, 0x00, 0x40, 0x60}));
  EXPECT_EQ(sdo_upload_request(1, 0x6041, 0), make(0x601, {0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0}));
  EXPECT_EQ(sdo_download_response(1, 0x6060, 0), make(0x581, {0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0}));
  EXPECT_EQ(sdo_upload_response(1, 0x6041, 0, 0x0237, 2), make(0x581, {0x4B, 0x41, 0x60, 0x00, 0x37, 0x02, 0, 0}));

  SdoMessage m;
  ASSERT_TRUE(decode_sdo_request(make(0x605, {0x27, 0x34, 0x12, 0x07, 0xAA, 0xBB, 0xCC, 0xDD}), m));
  EXPECT_EQ(m.kind, SdoKind::kDownloadRequest);
  EXPECT_EQ(m.node, 5);
  EXPECT_EQ(m.index, 0x1234);
  EXPECT_EQ(m.subindex, 7);
  EXPECT_EQ(m.size, 3);
  EXPECT_EQ(m.value, 0xCCBBAAu);  // the 4th byte is not part of a 3-byte value
  ASSERT_TRUE(decode_sdo_response(make(0x585, {0x43, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00}), m));
  EXPECT_EQ(m.kind, SdoKind::kUploadResponse);
  EXPECT_EQ(m.value, 0x00020192u);
  EXPECT_EQ(m.size, 4);
  // Segmented transfers are recognised as unsupported, not misread.
  ASSERT_TRUE(decode_sdo_request(make(0x605, {0x21, 0x00, 0x10, 0x00, 8, 0, 0, 0}), m));
  EXPECT_EQ(m.kind, SdoKind::kUnsupported);
  ASSERT_TRUE(decode_sdo_response(make(0x585, {0x41, 0x08, 0x10, 0x00, 12, 0, 0, 0}), m));
  EXPECT_EQ(m.kind, SdoKind::kUnsupported);
  EXPECT_FALSE(decode_sdo_response(make(0x605, {0x60, 0, 0, 0, 0, 0, 0, 0}), m));  // wrong direction
}

TEST(Cia402Frames, SdoAbortCarriesItsCode) {
  const CanFrame abort = sdo_abort(4, 0x2000, 0x01, kAbortNoObject, true);
  EXPECT_EQ(abort, make(0x584, {0x80, 0x00, 0x20, 0x01, 0x00, 0x00, 0x02, 0x06}));
  SdoMessage m;
  ASSERT_TRUE(decode_sdo_response(abort, m));
  EXPECT_EQ(m.kind, SdoKind::kAbort);
  EXPECT_EQ(m.abort_code, 0x06020000u);
  EXPECT_STREQ(sdo_abort_description(m.abort_code), "object does not exist in the object dictionary");
  EXPECT_STREQ(sdo_abort_description(0x06090030), "invalid value for parameter");
  EXPECT_STREQ(sdo_abort_description(0x12345678), "unknown abort code");
}

// ---- EMCY ----------------------------------------------------------------------------------

TEST(Cia402Frames, EmergencyDecodingAndMessage) {
  Emergency e;
  ASSERT_TRUE(decode_emcy(make(0x082, {0x10, 0x23, 0x03, 1, 2, 3, 4, 5}), e));
  EXPECT_EQ(e.node, 2);
  EXPECT_EQ(e.error_code, 0x2310);
  EXPECT_EQ(e.error_register, 0x03);
  EXPECT_EQ(e.vendor[4], 5);
  EXPECT_EQ(emcy_frame(e), make(0x082, {0x10, 0x23, 0x03, 1, 2, 3, 4, 5}));
  char text[160];
  EXPECT_STREQ(format_emcy(e, text, sizeof(text)),
               "EMCY 0x2310 continuous over-current (error register 0x03: generic, current)");
  EXPECT_FALSE(decode_emcy(make(0x080, {0, 0, 0, 0, 0, 0, 0, 0}), e));  // that is SYNC
  EXPECT_FALSE(decode_emcy(make(0x082, {0x10, 0x23}), e));
  // Exact entries, then the class of unknown codes.
  EXPECT_STREQ(emcy_description(0x8130), "life guard or heartbeat error");
  EXPECT_STREQ(emcy_description(0x4310), "excess temperature, drive");
  EXPECT_STREQ(emcy_description(0x3333), "voltage");
  EXPECT_STREQ(emcy_description(0x8199), "communication");
  EXPECT_STREQ(emcy_description(0x0000), "error reset or no error");
  // A tiny buffer is truncated and terminated.
  char tiny[8];
  format_emcy(e, tiny, sizeof(tiny));
  EXPECT_EQ(std::strlen(tiny), 7u);
}

// ---- CiA 402 state machine words --------------------------------------------------------------

TEST(Cia402Frames, StatuswordAndControlword) {
  for (DriveState s : {DriveState::kNotReadyToSwitchOn, DriveState::kSwitchOnDisabled, DriveState::kReadyToSwitchOn,
                       DriveState::kSwitchedOn, DriveState::kOperationEnabled, DriveState::kQuickStopActive,
                       DriveState::kFaultReactionActive, DriveState::kFault})
    EXPECT_EQ(decode_statusword(statusword_for(s)), s) << to_string(s);
  // Manufacturer and warning bits do not change the state.
  EXPECT_EQ(decode_statusword(0x1637 | kStatusWarning), DriveState::kOperationEnabled);
  EXPECT_EQ(decode_statusword(0x0008), DriveState::kFault);
  EXPECT_EQ(decode_controlword(kCwShutdown), DriveCommand::kShutdown);
  EXPECT_EQ(decode_controlword(kCwSwitchOn), DriveCommand::kSwitchOn);
  EXPECT_EQ(decode_controlword(kCwEnableOperation), DriveCommand::kEnableOperation);
  EXPECT_EQ(decode_controlword(kCwDisableVoltage), DriveCommand::kDisableVoltage);
  EXPECT_EQ(decode_controlword(kCwQuickStop), DriveCommand::kQuickStop);
  EXPECT_EQ(decode_controlword(kCwFaultReset), DriveCommand::kFaultReset);
  EXPECT_EQ(decode_controlword(0x010F), DriveCommand::kEnableOperation);  // halt bit is mode specific
}

// ---- a simulated drive, spoken to frame by frame ------------------------------------------------

class SimulatedDriveFrames : public ::testing::Test {
 protected:
  InProcessCanBus bus;
  InProcessCanPort& master = bus.add_port(256);
  InProcessCanPort& device_port = bus.add_port(16);
  struct Listener : CanListener {
    SimulatedCia402Drive* drive = nullptr;
    void on_can_frame(const CanFrame& f) noexcept override {
      if (f.id == kSyncId) {
        drive->sync_actuate();
        drive->sync_transmit();
      } else {
        drive->receive(f);
      }
    }
  } listener;
  SimulatedCia402Drive drive{5, device_port, true};

  void SetUp() override {
    listener.drive = &drive;
    device_port.set_listener(&listener);
  }
  CanFrame take() {
    CanFrame f;
    EXPECT_EQ(master.receive(f), CanStatus::kOk);
    return f;
  }
  SdoMessage sdo(const CanFrame& request) {
    EXPECT_EQ(master.send(request), CanStatus::kOk);
    SdoMessage m;
    EXPECT_TRUE(decode_sdo_response(take(), m));
    return m;
  }
  void write_ok(std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size) {
    const SdoMessage m = sdo(sdo_download_request(5, index, sub, value, size));
    ASSERT_EQ(m.kind, SdoKind::kDownloadResponse)
        << std::hex << index << ":" << int(sub) << " abort " << m.abort_code << " " << sdo_abort_description(m.abort_code);
  }
};

TEST_F(SimulatedDriveFrames, BootUpOnResetAndSdoServer) {
  master.send(nmt_frame(NmtCommand::kResetCommunication, 5));
  EXPECT_EQ(take(), make(0x705, {0x00}));  // boot-up
  EXPECT_EQ(drive.nmt_state(), NmtState::kPreOperational);
  SdoMessage m = sdo(sdo_upload_request(5, od::kDeviceType, 0));
  ASSERT_EQ(m.kind, SdoKind::kUploadResponse);
  EXPECT_EQ(m.value & 0xFFFF, 402u);
  // Unknown object, unknown sub-index, read-only, wrong length, bad value: aborts with their codes.
  EXPECT_EQ(sdo(sdo_upload_request(5, 0x2345, 0)).abort_code, kAbortNoObject);
  EXPECT_EQ(sdo(sdo_upload_request(5, od::kStatusword, 3)).abort_code, kAbortNoSubindex);
  EXPECT_EQ(sdo(sdo_download_request(5, od::kStatusword, 0, 0, 2)).abort_code, kAbortReadOnly);
  EXPECT_EQ(sdo(sdo_download_request(5, od::kModesOfOperation, 0, 10, 4)).abort_code, kAbortLength);
  EXPECT_EQ(sdo(sdo_download_request(5, od::kModesOfOperation, 0, 8, 1)).abort_code, kAbortValueRange);  // CSP: not here
  // Segmented download of a number (0x1000): a length error (strings take it, test_cia402_eds.cpp);
  // a block download: command specifier refused.
  master.send(make(0x605, {0x21, 0x00, 0x10, 0x00, 8, 0, 0, 0}));
  EXPECT_EQ(decode_sdo_response(take(), m), true);
  EXPECT_EQ(m.abort_code, kAbortLength);
  master.send(make(0x605, {0xC2, 0x00, 0x10, 0x00, 8, 0, 0, 0}));
  EXPECT_EQ(decode_sdo_response(take(), m), true);
  EXPECT_EQ(m.abort_code, kAbortCommand);
  write_ok(od::kModesOfOperation, 0, 10, 1);
  m = sdo(sdo_upload_request(5, od::kModesOfOperationDisplay, 0));
  EXPECT_EQ(m.value, 10u);
  EXPECT_EQ(m.size, 1);
  EXPECT_EQ(drive.sdo_aborts(), 7u);
}

TEST_F(SimulatedDriveFrames, PdoMappingRulesAndContents) {
  // Mapping while the PDO is valid, or an unmappable/too long map, is refused.
  write_ok(od::kTpdoCommunication, 1, kPdoInvalid | 0x185, 4);
  write_ok(od::kTpdoMapping, 0, 0, 1);
  write_ok(od::kTpdoMapping, 1, mapping_entry(od::kStatusword, 0, 16), 4);
  write_ok(od::kTpdoMapping, 2, mapping_entry(od::kPositionActual, 0, 32), 4);
  write_ok(od::kTpdoMapping, 3, mapping_entry(od::kTorqueActual, 0, 16), 4);
  write_ok(od::kTpdoMapping, 4, mapping_entry(od::kVelocityActual, 0, 32), 4);
  EXPECT_EQ(sdo(sdo_download_request(5, od::kTpdoMapping, 0, 4, 1)).abort_code, kAbortPdoLength);  // 96 bits
  write_ok(od::kTpdoMapping, 4, mapping_entry(od::kTargetTorque, 0, 16), 4);
  EXPECT_EQ(sdo(sdo_download_request(5, od::kTpdoMapping, 0, 4, 1)).abort_code, kAbortNotMappable);  // an RPDO object
  write_ok(od::kTpdoMapping, 0, 3, 1);
  EXPECT_EQ(sdo(sdo_download_request(5, od::kTpdoMapping, 1, 0, 4)).abort_code, kAbortDeviceState);  // count != 0
  write_ok(od::kTpdoCommunication, 2, kTransmissionSynchronous, 1);
  write_ok(od::kTpdoCommunication, 1, 0x185, 4);
  EXPECT_EQ(sdo(sdo_download_request(5, od::kTpdoMapping, 0, 0, 1)).abort_code, kAbortDeviceState);  // PDO valid
  // RPDO1: controlword + target torque, synchronous.
  write_ok(od::kRpdoCommunication, 1, kPdoInvalid | 0x205, 4);
  write_ok(od::kRpdoMapping, 0, 0, 1);
  write_ok(od::kRpdoMapping, 1, mapping_entry(od::kControlword, 0, 16), 4);
  write_ok(od::kRpdoMapping, 2, mapping_entry(od::kTargetTorque, 0, 16), 4);
  write_ok(od::kRpdoMapping, 0, 2, 1);
  write_ok(od::kRpdoCommunication, 2, kTransmissionSynchronous, 1);
  write_ok(od::kRpdoCommunication, 1, 0x205, 4);
  write_ok(od::kModesOfOperation, 0, 10, 1);

  // PDOs only in OPERATIONAL.
  master.send(sync_frame());
  EXPECT_EQ(master.pending(), 0u);
  master.send(nmt_frame(NmtCommand::kStart, 0));
  drive.set_actual_values(-123456, 7, -250, 99);
  master.send(sync_frame());
  CanFrame tpdo = take();
  EXPECT_EQ(tpdo.id, 0x185u);
  ASSERT_EQ(tpdo.dlc, 8);
  EXPECT_EQ(get_u16(&tpdo.data[0]), statusword_for(DriveState::kSwitchOnDisabled));
  EXPECT_EQ(get_i32(&tpdo.data[2]), -123456);
  EXPECT_EQ(get_i16(&tpdo.data[6]), -250);

  // The state machine through RPDO1, one transition per SYNC: the controlword acts at the SYNC.
  canopen::Emergency last_emcy;
  const auto command = [&](std::uint16_t cw, std::int16_t torque) {
    CanFrame f = make(0x205, {0, 0, 0, 0});
    put_u16(&f.data[0], cw);
    put_u16(&f.data[2], static_cast<std::uint16_t>(torque));
    master.send(f);
    EXPECT_EQ(master.pending(), 0u);  // synchronous: nothing happens before the SYNC
    master.send(sync_frame());
    CanFrame answer = take();
    while (answer.id != 0x185) {  // an EMCY ("error reset") leaves before the TPDO
      EXPECT_TRUE(decode_emcy(answer, last_emcy));
      answer = take();
    }
    return decode_statusword(get_u16(&answer.data[0]));
  };
  EXPECT_EQ(command(kCwShutdown, 0), DriveState::kReadyToSwitchOn);
  EXPECT_EQ(command(kCwSwitchOn, 0), DriveState::kSwitchedOn);
  EXPECT_EQ(drive.output_permille(), 0);
  EXPECT_EQ(command(kCwEnableOperation, 300), DriveState::kOperationEnabled);
  EXPECT_EQ(drive.output_permille(), 300);
  EXPECT_EQ(command(kCwEnableOperation, 5000), DriveState::kOperationEnabled);
  EXPECT_EQ(drive.output_permille(), 1000);  // 0x6072 clamps
  EXPECT_TRUE(drive.brake_engaged());        // 0x60FE:01 bit 0 still set
  write_ok(od::kDigitalOutputs, 1, 0, 4);
  EXPECT_FALSE(drive.brake_engaged());
  EXPECT_EQ(command(kCwDisableOperation, 300), DriveState::kSwitchedOn);
  EXPECT_EQ(drive.output_permille(), 0);
  EXPECT_TRUE(drive.brake_engaged());

  // A fault: EMCY and the fault bit; a fault reset needs the rising edge of bit 7.
  drive.inject_fault(0x4310);
  canopen::Emergency e;
  ASSERT_TRUE(decode_emcy(take(), e));
  EXPECT_EQ(e.error_code, 0x4310);
  EXPECT_EQ(e.error_register, 0x09);  // generic + temperature
  last_emcy.error_code = 0xFFFF;
  EXPECT_EQ(command(kCwFaultReset, 0), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(last_emcy.error_code, 0x0000);  // "error reset"
  drive.inject_fault(0x2310, true);
  take();
  EXPECT_EQ(command(kCwFaultReset, 0), DriveState::kFault);  // the cause persists
  drive.clear_fault_cause();
  EXPECT_EQ(command(kCwFaultReset, 0), DriveState::kFault);  // no new rising edge
  EXPECT_EQ(command(kCwDisableVoltage, 0), DriveState::kFault);
  EXPECT_EQ(command(kCwFaultReset, 0), DriveState::kSwitchOnDisabled);
}

TEST_F(SimulatedDriveFrames, HeartbeatProducerAndConsumer) {
  write_ok(od::kProducerHeartbeat, 0, 10, 2);
  write_ok(od::kConsumerHeartbeat, 1, (127u << 16) | 30u, 4);
  master.send(nmt_frame(NmtCommand::kStart, 5));
  for (int k = 0; k < 9; ++k) drive.advance_time(1e-3);
  EXPECT_EQ(master.pending(), 0u);
  drive.advance_time(1e-3);
  EXPECT_EQ(take(), make(0x705, {0x05}));
  // The consumer arms at the master's first heartbeat, then faults 30 ms after the last.
  for (int k = 0; k < 100; ++k) drive.advance_time(1e-3);
  while (master.pending()) take();
  EXPECT_NE(drive.state(), DriveState::kFault);
  master.send(heartbeat_frame(127, NmtState::kOperational));
  for (int k = 0; k < 30; ++k) drive.advance_time(1e-3);
  while (master.pending()) take();
  EXPECT_NE(drive.state(), DriveState::kFault);
  drive.advance_time(1e-3);
  EXPECT_EQ(drive.state(), DriveState::kFault);
  bool emcy_seen = false;
  CanFrame f;
  while (master.receive(f) == CanStatus::kOk) {
    canopen::Emergency e;
    if (decode_emcy(f, e)) emcy_seen = e.error_code == 0x8130;
  }
  EXPECT_TRUE(emcy_seen);
  // A lost heartbeat: nothing more from the producer.
  drive.set_heartbeat_enabled(false);
  for (int k = 0; k < 50; ++k) drive.advance_time(1e-3);
  EXPECT_EQ(master.pending(), 0u);
}

TEST(Cia402InProcessBus, BroadcastOverflowAndBusOff) {
  InProcessCanBus bus;
  InProcessCanPort& a = bus.add_port(2);
  InProcessCanPort& b = bus.add_port(2);
  InProcessCanPort& c = bus.add_port(8);
  ASSERT_EQ(a.send(make(0x100, {1})), CanStatus::kOk);
  EXPECT_EQ(a.pending(), 0u);  // not to itself
  EXPECT_EQ(b.pending(), 1u);
  EXPECT_EQ(c.pending(), 1u);
  a.send(make(0x101, {2}));
  a.send(make(0x102, {3}));  // b overflows
  EXPECT_EQ(b.overflows(), 1u);
  CanFrame f;
  EXPECT_EQ(b.receive(f), CanStatus::kError);  // the overrun is reported once
  EXPECT_EQ(b.receive(f), CanStatus::kOk);
  EXPECT_EQ(f.id, 0x100u);  // in order
  EXPECT_EQ(c.wait_readable(1.0), CanStatus::kOk);
  bus.set_bus_off(true);
  EXPECT_EQ(a.send(make(0x103, {})), CanStatus::kBusOff);
  EXPECT_EQ(c.receive(f), CanStatus::kBusOff);
  bus.set_bus_off(false);
  EXPECT_EQ(c.receive(f), CanStatus::kOk);
  CanFrame too_long = make(0x104, {});
  too_long.dlc = 9;
  EXPECT_EQ(a.send(too_long), CanStatus::kError);
}

}  // namespace
}  // namespace freewrist
