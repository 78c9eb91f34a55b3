#include "freewrist/sim/simulated_devices.hpp"

#include <cstdlib>
#include <cstring>

namespace freewrist {

using canopen::DriveCommand;
using canopen::DriveState;
using canopen::NmtState;
using canopen::SdoKind;
using canopen::SdoMessage;
namespace od = canopen::od;

namespace {
constexpr std::uint16_t kLabelIndex = 0x2000;  // manufacturer-specific: a label (VISIBLE_STRING)
constexpr std::uint16_t kIdentity = 0x1018;
}  // namespace

// ---- the CANopen node ----------------------------------------------------------------

SimulatedCanopenNode::SimulatedCanopenNode(std::uint8_t node_id, CanTransport& port, std::uint32_t device_type,
                                           const char* device_name) noexcept
    : id_(node_id), port_(port), device_type_(device_type), device_name_(device_name) {}

void SimulatedCanopenNode::window_expired() noexcept {
  ++window_discards_;
  if (window_emcy_sent_) return;
  window_emcy_sent_ = true;
  send_emergency(0x8100, static_cast<std::uint8_t>(error_register_ | 0x11));  // communication
}

int SimulatedCanopenNode::read_string(std::uint16_t index, char* out) const noexcept {
  if (index == od::kManufacturerDeviceName) {
    const int n = static_cast<int>(std::strlen(device_name_));
    const int size = n > kStringBytes ? kStringBytes : n;
    std::memcpy(out, device_name_, static_cast<std::size_t>(size));
    return size;
  }
  std::memcpy(out, label_, static_cast<std::size_t>(label_size_));
  return label_size_;
}

void SimulatedCanopenNode::transmit(const CanFrame& frame) noexcept { port_.send(frame); }

void SimulatedCanopenNode::send_emergency(std::uint16_t error_code, std::uint8_t error_register) noexcept {
  canopen::Emergency e;
  e.node = id_;
  e.error_code = error_code;
  e.error_register = error_register;
  transmit(canopen::emcy_frame(e));
}

void SimulatedCanopenNode::reset_communication() noexcept {
  for (Pdo& p : rpdo_) p = Pdo{};
  for (Pdo& p : tpdo_) p = Pdo{};
  cob_id_sync_ = canopen::kSyncId;
  cycle_period_us_ = 0;
  window_us_ = 0;
  counter_overflow_ = 0;
  segmented_ = Segmented{};
  producer_ms_ = 0;
  consumer_ = 0;
  heartbeat_elapsed_s_ = 0.0;
  master_silent_s_ = 0.0;
  master_seen_ = false;
  master_lost_ = false;
  delayed_count_ = 0;
  on_reset_communication();
  nmt_ = NmtState::kPreOperational;
  if (heartbeat_enabled_) transmit(canopen::heartbeat_frame(id_, NmtState::kBootUp));
}

int SimulatedCanopenNode::tpdo_mapping(int p, std::uint32_t* entries) const noexcept {
  if (p < 0 || p >= kPdos) return 0;
  for (int i = 0; i < tpdo_[static_cast<std::size_t>(p)].count; ++i) entries[i] = tpdo_[static_cast<std::size_t>(p)].map[i];
  return tpdo_[static_cast<std::size_t>(p)].count;
}

int SimulatedCanopenNode::rpdo_mapping(int p, std::uint32_t* entries) const noexcept {
  if (p < 0 || p >= kPdos) return 0;
  for (int i = 0; i < rpdo_[static_cast<std::size_t>(p)].count; ++i) entries[i] = rpdo_[static_cast<std::size_t>(p)].map[i];
  return rpdo_[static_cast<std::size_t>(p)].count;
}

void SimulatedCanopenNode::receive(const CanFrame& f) noexcept {
  if (f.error() || f.remote() || f.extended()) return;
  canopen::NmtCommand command;
  std::uint8_t target = 0;
  if (canopen::decode_nmt(f, command, target)) {
    if (target != 0 && target != id_) return;
    const bool was_operational = nmt_ == NmtState::kOperational;
    switch (command) {
      case canopen::NmtCommand::kStart: nmt_ = NmtState::kOperational; break;
      case canopen::NmtCommand::kStop: nmt_ = NmtState::kStopped; break;
      case canopen::NmtCommand::kEnterPreOperational: nmt_ = NmtState::kPreOperational; break;
      case canopen::NmtCommand::kResetNode: on_reset_node(); reset_communication(); break;
      case canopen::NmtCommand::kResetCommunication: reset_communication(); break;
    }
    if (was_operational && nmt_ != NmtState::kOperational) on_left_operational();
    return;
  }
  if (f.id == canopen::kSdoRxBase + id_) {
    if (nmt_ != NmtState::kStopped) serve_sdo(f);
    return;
  }
  std::uint8_t hb_node = 0;
  NmtState hb_state;
  if (canopen::decode_heartbeat(f, hb_node, hb_state)) {
    if (consumer_ != 0 && hb_node == ((consumer_ >> 16) & 0x7F)) {
      master_seen_ = true;
      master_silent_s_ = 0.0;
      master_lost_ = false;
    }
    return;
  }
  if (nmt_ != NmtState::kOperational) return;
  for (Pdo& p : rpdo_) {
    if ((p.cob_id & canopen::kPdoInvalid) != 0 || f.id != (p.cob_id & 0x7FF)) continue;
    int bytes = 0;
    for (int i = 0; i < p.count; ++i) bytes += canopen::mapping_bits(p.map[i]) / 8;
    if (f.dlc < bytes) {
      send_emergency(0x8210, static_cast<std::uint8_t>(error_register_ | 0x11));
      return;
    }
    if (p.transmission <= 240) {
      for (int i = 0; i < 8; ++i) p.data[i] = f.data[i];
      p.latched = true;
    } else {
      apply_rpdo(p, f.data);
      on_event_rpdo();
    }
    return;
  }
}

void SimulatedCanopenNode::apply_rpdo(const Pdo& pdo, const std::uint8_t* data) noexcept {
  int offset = 0;
  for (int i = 0; i < pdo.count; ++i) {
    const int bytes = canopen::mapping_bits(pdo.map[i]) / 8;
    if (bytes > 4 || offset + bytes > 8) break;
    std::uint32_t value = 0;
    for (int b = 0; b < bytes; ++b) value |= static_cast<std::uint32_t>(data[offset + b]) << (8 * b);
    app_write(canopen::mapping_index(pdo.map[i]), canopen::mapping_subindex(pdo.map[i]), value);
    offset += bytes;
  }
}

void SimulatedCanopenNode::sync_actuate() noexcept {
  if (nmt_ == NmtState::kOperational) {
    for (Pdo& p : rpdo_) {
      if (!p.latched) continue;
      p.latched = false;
      apply_rpdo(p, p.data);
    }
  }
  on_sync_actuated();
}

void SimulatedCanopenNode::send_tpdo(Pdo& p) noexcept {
  CanFrame f;
  f.id = p.cob_id & 0x7FF;
  int offset = 0;
  for (int i = 0; i < p.count; ++i) {
    const int bytes = canopen::mapping_bits(p.map[i]) / 8;
    if (bytes > 4 || offset + bytes > 8) break;  // check_mapping keeps maps within 64 bits
    const std::uint32_t value = read_object(canopen::mapping_index(p.map[i]), canopen::mapping_subindex(p.map[i]));
    for (int b = 0; b < bytes; ++b) f.data[offset + b] = static_cast<std::uint8_t>((value >> (8 * b)) & 0xFF);
    offset += bytes;
  }
  f.dlc = static_cast<std::uint8_t>(offset);
  if (delay_syncs_ > 0) {
    if (delayed_count_ < kDelayQueue) delayed_[static_cast<std::size_t>(delayed_count_++)] = Delayed{f, syncs_ + static_cast<std::uint64_t>(delay_syncs_)};
    return;
  }
  ++tpdos_sent_;
  transmit(f);
}

void SimulatedCanopenNode::sync_transmit(std::uint8_t counter) noexcept {
  ++syncs_;
  window_emcy_sent_ = false;
  // Late frames whose time has come leave first, in order.
  int kept = 0;
  for (int i = 0; i < delayed_count_; ++i) {
    const Delayed& d = delayed_[static_cast<std::size_t>(i)];
    if (d.release_sync <= syncs_) {
      ++tpdos_sent_;
      transmit(d.frame);
    } else {
      delayed_[static_cast<std::size_t>(kept++)] = d;
    }
  }
  delayed_count_ = kept;
  if (nmt_ != NmtState::kOperational) return;
  const bool drop = drop_remaining_ != 0;
  if (drop_remaining_ > 0) --drop_remaining_;
  for (Pdo& p : tpdo_) {
    if ((p.cob_id & canopen::kPdoInvalid) != 0 || p.transmission == 0 || p.transmission > 240) continue;
    // CiA 301: with a SYNC start value and a SYNC counter, the first
    // transmission waits for that counter, then every transmission-th SYNC.
    if (p.sync_start != 0 && counter_overflow_ != 0 && counter != 0 && !p.started) {
      if (counter != p.sync_start) continue;
      p.started = true;
      p.sync_counter = 0;
      if (!drop) send_tpdo(p);
      continue;
    }
    if (++p.sync_counter < p.transmission) continue;
    p.sync_counter = 0;
    if (!drop) send_tpdo(p);
  }
}

void SimulatedCanopenNode::advance_time(double dt) noexcept {
  if (producer_ms_ > 0 && heartbeat_enabled_) {
    heartbeat_elapsed_s_ += dt;
    const double period = producer_ms_ * 1e-3;
    if (heartbeat_elapsed_s_ >= period - 1e-9) {
      heartbeat_elapsed_s_ -= period;
      if (heartbeat_elapsed_s_ > period) heartbeat_elapsed_s_ = 0.0;
      transmit(canopen::heartbeat_frame(id_, nmt_));
    }
  }
  const std::uint32_t timeout_ms = consumer_ & 0xFFFF;
  if (timeout_ms != 0 && master_seen_ && !master_lost_) {
    master_silent_s_ += dt;
    if (master_silent_s_ > timeout_ms * 1e-3 + 1e-9) {
      master_lost_ = true;
      on_master_lost();
    }
  }
}

// ---- object dictionary -----------------------------------------------------------------

SimulatedCanopenNode::Lookup SimulatedCanopenNode::object(std::uint16_t index, std::uint8_t sub,
                                                          ObjectInfo& info) const noexcept {
  info = ObjectInfo{};
  const auto one = [&](std::uint8_t size, bool writable) {
    if (sub != 0) return Lookup::kNoSubindex;
    info.size = size;
    info.writable = writable;
    return Lookup::kFound;
  };
  switch (index) {
    case od::kDeviceType: return one(4, false);
    case od::kErrorRegister: return one(1, false);
    case od::kCobIdSync: return one(4, true);
    case od::kCommunicationCyclePeriod: return one(4, true);
    case od::kSynchronousWindowLength: return one(4, true);
    case od::kSyncCounterOverflow: return one(1, true);
    case od::kManufacturerDeviceName:
    case kLabelIndex:
      if (sub != 0) return Lookup::kNoSubindex;
      info.size = kStringBytes;
      info.string = true;
      info.writable = index == kLabelIndex;
      return Lookup::kFound;
    case od::kProducerHeartbeat: return one(2, true);
    case kIdentity:  // 0x1018: sub 1 vendor-ID
      if (sub > 1) return Lookup::kNoSubindex;
      info.size = sub == 0 ? 1 : 4;
      return Lookup::kFound;
    case od::kConsumerHeartbeat:
      if (sub > 1) return Lookup::kNoSubindex;
      info.size = sub == 0 ? 1 : 4;
      info.writable = sub == 1;
      return Lookup::kFound;
    default: break;
  }
  const bool rpdo_comm = index >= od::kRpdoCommunication && index < od::kRpdoCommunication + kPdos;
  const bool tpdo_comm = index >= od::kTpdoCommunication && index < od::kTpdoCommunication + kPdos;
  if (rpdo_comm || tpdo_comm) {
    // RPDO: 1 COB-ID, 2 transmission type; TPDO also 3 inhibit time, 5 event timer, 6 SYNC start value.
    if (sub > (tpdo_comm ? 6 : 2) || sub == 4) return Lookup::kNoSubindex;
    info.size = sub == 1 ? 4 : (sub == 3 || sub == 5 ? 2 : 1);
    info.writable = sub != 0;
    return Lookup::kFound;
  }
  const bool rpdo_map = index >= od::kRpdoMapping && index < od::kRpdoMapping + kPdos;
  const bool tpdo_map = index >= od::kTpdoMapping && index < od::kTpdoMapping + kPdos;
  if (rpdo_map || tpdo_map) {
    if (sub > kMaxEntries) return Lookup::kNoSubindex;
    info.size = sub == 0 ? 1 : 4;
    info.writable = true;
    return Lookup::kFound;
  }
  if (index >= 0x6000) return app_object(index, sub, info);
  return Lookup::kNoObject;
}

std::uint32_t SimulatedCanopenNode::read_object(std::uint16_t index, std::uint8_t sub) const noexcept {
  switch (index) {
    case od::kDeviceType: return device_type_;
    case od::kErrorRegister: return error_register_;
    case od::kCobIdSync: return cob_id_sync_;
    case od::kCommunicationCyclePeriod: return cycle_period_us_;
    case od::kSynchronousWindowLength: return window_us_;
    case od::kSyncCounterOverflow: return counter_overflow_;
    case od::kProducerHeartbeat: return producer_ms_;
    case kIdentity: return sub == 0 ? 1u : 0u;
    case od::kConsumerHeartbeat: return sub == 0 ? 1u : consumer_;
    default: break;
  }
  if (index >= od::kRpdoCommunication && index < od::kRpdoCommunication + kPdos) {
    const Pdo& p = rpdo_[index - od::kRpdoCommunication];
    return sub == 0 ? 2u : (sub == 1 ? p.cob_id : p.transmission);
  }
  if (index >= od::kTpdoCommunication && index < od::kTpdoCommunication + kPdos) {
    const Pdo& p = tpdo_[index - od::kTpdoCommunication];
    return sub == 0 ? 6u : (sub == 1 ? p.cob_id : (sub == 2 ? p.transmission : (sub == 6 ? p.sync_start : 0u)));
  }
  if (index >= od::kRpdoMapping && index < od::kRpdoMapping + kPdos) {
    const Pdo& p = rpdo_[index - od::kRpdoMapping];
    return sub == 0 ? p.count : p.map[sub - 1];
  }
  if (index >= od::kTpdoMapping && index < od::kTpdoMapping + kPdos) {
    const Pdo& p = tpdo_[index - od::kTpdoMapping];
    return sub == 0 ? p.count : p.map[sub - 1];
  }
  return app_read(index, sub);
}

std::uint32_t SimulatedCanopenNode::check_mapping(const Pdo& pdo, int count, bool rx) const noexcept {
  if (count > kMaxEntries) return canopen::kAbortValueRange;
  int bits = 0;
  for (int i = 0; i < count; ++i) {
    const std::uint32_t e = pdo.map[i];
    ObjectInfo info;
    if (object(canopen::mapping_index(e), canopen::mapping_subindex(e), info) != Lookup::kFound)
      return canopen::kAbortNoObject;
    if (!(rx ? info.rx_mappable : info.tx_mappable)) return canopen::kAbortNotMappable;
    if (canopen::mapping_bits(e) != 8 * info.size) return canopen::kAbortNotMappable;
    bits += canopen::mapping_bits(e);
  }
  return bits > 64 ? canopen::kAbortPdoLength : 0;
}

std::uint32_t SimulatedCanopenNode::write_object(std::uint16_t index, std::uint8_t sub, std::uint32_t value) noexcept {
  switch (index) {
    case od::kCobIdSync: cob_id_sync_ = value; return 0;
    case od::kCommunicationCyclePeriod: cycle_period_us_ = value; return 0;
    case od::kSynchronousWindowLength: window_us_ = value; return 0;
    case od::kSyncCounterOverflow:
      // CiA 301: only while the communication cycle period is 0; 0 or 2..240.
      if (cycle_period_us_ != 0) return canopen::kAbortDeviceState;
      if (value == 1 || value > 240) return canopen::kAbortValueRange;
      counter_overflow_ = static_cast<std::uint8_t>(value);
      return 0;
    case od::kProducerHeartbeat:
      producer_ms_ = static_cast<std::uint16_t>(value);
      heartbeat_elapsed_s_ = 0.0;
      return 0;
    case od::kConsumerHeartbeat:
      consumer_ = value;
      master_seen_ = false;
      master_lost_ = false;
      master_silent_s_ = 0.0;
      return 0;
    default: break;
  }
  const bool rpdo_comm = index >= od::kRpdoCommunication && index < od::kRpdoCommunication + kPdos;
  const bool tpdo_comm = index >= od::kTpdoCommunication && index < od::kTpdoCommunication + kPdos;
  if (rpdo_comm || tpdo_comm) {
    Pdo& p = rpdo_comm ? rpdo_[index - od::kRpdoCommunication] : tpdo_[index - od::kTpdoCommunication];
    if (sub == 1) {
      const bool valid = (value & canopen::kPdoInvalid) == 0;
      if (valid && p.count == 0) return canopen::kAbortValueRange;  // nothing mapped
      p.cob_id = value;
      p.sync_counter = 0;
      p.started = false;
      p.latched = false;
    } else if (sub == 3 || sub == 5) {
      if (sub == 3 && (p.cob_id & canopen::kPdoInvalid) == 0) return canopen::kAbortDeviceState;
    } else if (sub == 6) {
      if ((p.cob_id & canopen::kPdoInvalid) == 0) return canopen::kAbortDeviceState;
      if (value > 240) return canopen::kAbortValueRange;
      p.sync_start = static_cast<std::uint8_t>(value);
    } else {
      if ((p.cob_id & canopen::kPdoInvalid) == 0) return canopen::kAbortDeviceState;
      if (rpdo_comm && value > 240 && value < 254) return canopen::kAbortValueRange;
      if (tpdo_comm && value > 240 && value < 252) return canopen::kAbortValueRange;
      p.transmission = static_cast<std::uint8_t>(value);
    }
    return 0;
  }
  const bool rpdo_map = index >= od::kRpdoMapping && index < od::kRpdoMapping + kPdos;
  const bool tpdo_map = index >= od::kTpdoMapping && index < od::kTpdoMapping + kPdos;
  if (rpdo_map || tpdo_map) {
    Pdo& p = rpdo_map ? rpdo_[index - od::kRpdoMapping] : tpdo_[index - od::kTpdoMapping];
    // CiA 301: the map changes only while the PDO is invalid, entries only while sub 0 is 0.
    if ((p.cob_id & canopen::kPdoInvalid) == 0) return canopen::kAbortDeviceState;
    if (sub == 0) {
      if (value > kMaxEntries) return canopen::kAbortValueRange;
      const std::uint32_t abort = check_mapping(p, static_cast<int>(value), rpdo_map);
      if (abort != 0) return abort;
      p.count = static_cast<std::uint8_t>(value);
      return 0;
    }
    if (p.count != 0) return canopen::kAbortDeviceState;
    p.map[sub - 1] = value;
    return 0;
  }
  return app_write(index, sub, value);
}

void SimulatedCanopenNode::serve_segment(const CanFrame& f) noexcept {
  Segmented& t = segmented_;
  const std::uint8_t command = f.data[0];
  const auto abort = [&](std::uint32_t code) {
    ++sdo_aborts_;
    last_abort_ = code;
    t.active = false;
    transmit(canopen::sdo_abort(id_, t.index, t.subindex, code, true));
  };
  if (((command >> 4) & 1) != t.toggle) return abort(0x05030000);  // toggle bit not alternated
  CanFrame r;
  r.id = canopen::kSdoTxBase + id_;
  r.dlc = 8;
  if (t.download) {
    if ((command & 0xE0) != 0x00) return abort(canopen::kAbortCommand);
    const int n = 7 - ((command >> 1) & 0x07);
    if (t.offset + n > kStringBytes) return abort(0x06070012);  // too long
    std::memcpy(t.data + t.offset, &f.data[1], static_cast<std::size_t>(n));
    t.offset += n;
    r.data[0] = static_cast<std::uint8_t>(0x20 | (t.toggle << 4));
    if (command & 0x01) {
      if (t.size >= 0 && t.offset != t.size) return abort(canopen::kAbortLength);
      std::memcpy(label_, t.data, static_cast<std::size_t>(t.offset));
      label_size_ = t.offset;
      t.active = false;
    }
  } else {
    if ((command & 0xE0) != 0x60) return abort(canopen::kAbortCommand);
    const int n = t.size - t.offset < 7 ? t.size - t.offset : 7;
    const bool last = t.offset + n >= t.size;
    r.data[0] = static_cast<std::uint8_t>((t.toggle << 4) | ((7 - n) << 1) | (last ? 1 : 0));
    std::memcpy(&r.data[1], t.data + t.offset, static_cast<std::size_t>(n));
    t.offset += n;
    if (last) t.active = false;
  }
  t.toggle ^= 1;
  transmit(r);
}

void SimulatedCanopenNode::serve_sdo(const CanFrame& f) noexcept {
  ++sdo_requests_;
  SdoMessage m;
  canopen::decode_sdo_request(f, m);
  const auto abort = [&](std::uint32_t code) {
    ++sdo_aborts_;
    last_abort_ = code;
    transmit(canopen::sdo_abort(id_, m.index, m.subindex, code, true));
  };
  if (m.kind == SdoKind::kAbort) {
    segmented_.active = false;
    return;
  }
  const std::uint8_t ccs = f.dlc == 8 ? static_cast<std::uint8_t>(f.data[0] >> 5) : 7;
  if (segmented_.active && (ccs == 0 || ccs == 3)) return serve_segment(f);
  const bool segmented_download = ccs == 1 && (f.data[0] & 0x02) == 0;
  if (m.kind != SdoKind::kDownloadRequest && m.kind != SdoKind::kUploadRequest && !segmented_download) {
    abort(canopen::kAbortCommand);  // block transfers are not served
    return;
  }
  if (segmented_download) {
    m.index = get_u16(&f.data[1]);
    m.subindex = f.data[3];
  }
  segmented_.active = false;
  ObjectInfo info;
  const Lookup found = object(m.index, m.subindex, info);
  if (found == Lookup::kNoObject) return abort(canopen::kAbortNoObject);
  if (found == Lookup::kNoSubindex) return abort(canopen::kAbortNoSubindex);
  if (info.string) {
    Segmented& t = segmented_;
    t = Segmented{};
    t.index = m.index;
    t.subindex = m.subindex;
    CanFrame r;
    r.id = canopen::kSdoTxBase + id_;
    r.dlc = 8;
    put_u16(&r.data[1], m.index);
    r.data[3] = m.subindex;
    if (m.kind == SdoKind::kUploadRequest) {  // always segmented, size indicated
      t.active = true;
      t.size = read_string(m.index, t.data);
      r.data[0] = 0x41;
      put_u32(&r.data[4], static_cast<std::uint32_t>(t.size));
      transmit(r);
      return;
    }
    if (!info.writable) return abort(canopen::kAbortReadOnly);
    if (!segmented_download) {  // an expedited string of up to 4 bytes
      const int n = m.size == 0 ? 4 : m.size;
      std::memcpy(label_, &f.data[4], static_cast<std::size_t>(n));
      label_size_ = n;
      transmit(canopen::sdo_download_response(id_, m.index, m.subindex));
      return;
    }
    const bool sized = (f.data[0] & 0x01) != 0;
    t.size = sized ? static_cast<int>(get_u32(&f.data[4])) : -1;
    if (t.size > kStringBytes) return abort(0x06070012);  // data type length too high
    t.active = true;
    t.download = true;
    transmit(canopen::sdo_download_response(id_, m.index, m.subindex));
    return;
  }
  if (segmented_download) return abort(canopen::kAbortLength);  // a number never needs segments
  if (m.kind == SdoKind::kUploadRequest) {
    transmit(canopen::sdo_upload_response(id_, m.index, m.subindex, read_object(m.index, m.subindex), info.size));
    return;
  }
  if (!info.writable) return abort(canopen::kAbortReadOnly);
  if (m.size != 0 && m.size != info.size) return abort(canopen::kAbortLength);
  const std::uint32_t code = write_object(m.index, m.subindex, m.value);
  if (code != 0) return abort(code);
  transmit(canopen::sdo_download_response(id_, m.index, m.subindex));
}

// ---- the CiA 402 drive ----------------------------------------------------------------

SimulatedCia402Drive::SimulatedCia402Drive(std::uint8_t node_id, CanTransport& port, bool has_aux_encoder) noexcept
    : SimulatedCanopenNode(node_id, port, 0x00020000u | canopen::kProfileDrive, kDeviceName), has_aux_(has_aux_encoder) {}

SimulatedCanopenNode::Lookup SimulatedCia402Drive::app_object(std::uint16_t index, std::uint8_t sub,
                                                              ObjectInfo& info) const noexcept {
  const auto one = [&](std::uint8_t size, bool writable, bool rx, bool tx) {
    if (sub != 0) return Lookup::kNoSubindex;
    info.size = size;
    info.writable = writable;
    info.rx_mappable = rx;
    info.tx_mappable = tx;
    return Lookup::kFound;
  };
  switch (index) {
    case od::kControlword: return one(2, true, true, false);
    case od::kStatusword: return one(2, false, false, true);
    case od::kModesOfOperation: return one(1, true, true, false);
    case od::kModesOfOperationDisplay: return one(1, false, false, true);
    case od::kPositionActual: return one(4, false, false, true);
    case od::kVelocityActual: return one(4, false, false, true);
    case od::kTargetTorque: return one(2, true, true, false);
    case od::kMaxTorque: return one(2, true, true, false);
    case od::kRatedTorque: return one(4, true, false, false);
    case od::kTorqueActual: return one(2, false, false, true);
    case od::kAdditionalPositionActual:
      if (!has_aux_) return Lookup::kNoObject;
      if (sub > 1) return Lookup::kNoSubindex;
      info.size = sub == 0 ? 1 : 4;
      info.tx_mappable = sub == 1;
      return Lookup::kFound;
    case od::kDigitalOutputs:
      if (sub > 1) return Lookup::kNoSubindex;
      info.size = sub == 0 ? 1 : 4;
      info.writable = sub == 1;
      info.rx_mappable = sub == 1;
      return Lookup::kFound;
    default: return Lookup::kNoObject;
  }
}

std::uint32_t SimulatedCia402Drive::app_read(std::uint16_t index, std::uint8_t sub) const noexcept {
  switch (index) {
    case od::kControlword: return controlword_;
    case od::kStatusword: return statusword();
    case od::kModesOfOperation:
    case od::kModesOfOperationDisplay: return static_cast<std::uint8_t>(mode_);
    case od::kPositionActual: return static_cast<std::uint32_t>(position_);
    case od::kVelocityActual: return static_cast<std::uint32_t>(velocity_);
    case od::kTargetTorque: return static_cast<std::uint16_t>(target_torque_);
    case od::kMaxTorque: return max_torque_permille_;
    case od::kRatedTorque: return rated_torque_mnm_;
    case od::kTorqueActual: return static_cast<std::uint16_t>(torque_actual_);
    case od::kAdditionalPositionActual: return sub == 0 ? 1u : static_cast<std::uint32_t>(aux_position_);
    case od::kDigitalOutputs: return sub == 0 ? 1u : digital_outputs_;
    default: return 0;
  }
}

std::uint32_t SimulatedCia402Drive::app_write(std::uint16_t index, std::uint8_t, std::uint32_t value) noexcept {
  switch (index) {
    case od::kControlword: controlword_ = static_cast<std::uint16_t>(value); return 0;
    case od::kModesOfOperation: {
      const std::int8_t mode = static_cast<std::int8_t>(value & 0xFF);
      if (mode != canopen::kModeCyclicSynchronousTorque) return canopen::kAbortValueRange;  // CST only
      mode_ = mode;
      return 0;
    }
    case od::kTargetTorque: target_torque_ = static_cast<std::int16_t>(value & 0xFFFF); return 0;
    case od::kMaxTorque:
      if (value == 0 || value > 32767) return canopen::kAbortValueRange;
      max_torque_permille_ = static_cast<std::uint16_t>(value);
      return 0;
    case od::kRatedTorque:
      if (value == 0) return canopen::kAbortValueRange;
      rated_torque_mnm_ = value;
      return 0;
    case od::kDigitalOutputs: digital_outputs_ = value; return 0;
    default: return canopen::kAbortReadOnly;
  }
}

void SimulatedCia402Drive::enter_fault(std::uint16_t error_code, std::uint8_t error_register, bool emergency) noexcept {
  state_ = DriveState::kFault;
  error_register_ = error_register;
  enable_wait_ = 0;
  if (emergency) send_emergency(error_code, error_register);
}

void SimulatedCia402Drive::inject_fault(std::uint16_t error_code, bool persistent, bool emergency) noexcept {
  fault_persistent_ = persistent;
  std::uint8_t reg = 0x01;
  switch (error_code >> 12) {
    case 0x2: reg |= 0x02; break;
    case 0x3: reg |= 0x04; break;
    case 0x4: reg |= 0x08; break;
    case 0x8: reg |= 0x10; break;
    default: reg |= 0x80; break;
  }
  enter_fault(error_code, reg, emergency);
}

void SimulatedCia402Drive::on_reset_node() noexcept {
  state_ = DriveState::kSwitchOnDisabled;
  controlword_ = 0;
  target_torque_ = 0;
  digital_outputs_ = canopen::kDigitalOutputSetBrake;
  fault_persistent_ = false;
  error_register_ = 0;
  enable_wait_ = 0;
}

void SimulatedCia402Drive::on_left_operational() noexcept {
  if (state_ == DriveState::kOperationEnabled) enter_fault(0x8100, 0x11);  // communication
}

void SimulatedCia402Drive::on_master_lost() noexcept {
  if (state_ != DriveState::kFault) enter_fault(0x8130, 0x11);  // life guard / heartbeat error
}

void SimulatedCia402Drive::step_state_machine() noexcept {
  const DriveCommand command = canopen::decode_controlword(controlword_);
  const bool reset_edge = command == DriveCommand::kFaultReset && !fault_reset_previous_;
  fault_reset_previous_ = command == DriveCommand::kFaultReset;
  switch (state_) {
    case DriveState::kNotReadyToSwitchOn: state_ = DriveState::kSwitchOnDisabled; break;
    case DriveState::kFault:
    case DriveState::kFaultReactionActive:
      if (reset_edge && !fault_persistent_) {
        state_ = DriveState::kSwitchOnDisabled;
        error_register_ = 0;
        send_emergency(0x0000, 0);  // error reset
      }
      break;
    case DriveState::kSwitchOnDisabled:
      if (command == DriveCommand::kShutdown) state_ = DriveState::kReadyToSwitchOn;
      break;
    case DriveState::kReadyToSwitchOn:
      // "Switch on" (bit 3 don't care): 0x07, or 0x0F (which enables operation at the next SYNC).
      if (command == DriveCommand::kSwitchOn || command == DriveCommand::kEnableOperation)
        state_ = DriveState::kSwitchedOn;
      if (command == DriveCommand::kDisableVoltage || command == DriveCommand::kQuickStop)
        state_ = DriveState::kSwitchOnDisabled;
      break;
    case DriveState::kSwitchedOn:
      if (command == DriveCommand::kEnableOperation && mode_ == canopen::kModeCyclicSynchronousTorque) {
        if (enable_wait_ >= enable_delay_syncs_) {
          state_ = DriveState::kOperationEnabled;
          enable_wait_ = 0;
        } else {
          ++enable_wait_;
        }
      } else {
        enable_wait_ = 0;
      }
      if (command == DriveCommand::kShutdown) state_ = DriveState::kReadyToSwitchOn;
      if (command == DriveCommand::kDisableVoltage || command == DriveCommand::kQuickStop)
        state_ = DriveState::kSwitchOnDisabled;
      break;
    case DriveState::kOperationEnabled:
      if (command == DriveCommand::kSwitchOn) state_ = DriveState::kSwitchedOn;  // disable operation
      if (command == DriveCommand::kShutdown) state_ = DriveState::kReadyToSwitchOn;
      if (command == DriveCommand::kDisableVoltage) state_ = DriveState::kSwitchOnDisabled;
      if (command == DriveCommand::kQuickStop) state_ = DriveState::kQuickStopActive;
      break;
    case DriveState::kQuickStopActive:
      // Torque is off at once in CST; the drive then goes to SWITCH ON DISABLED.
      state_ = DriveState::kSwitchOnDisabled;
      break;
    case DriveState::kUnknown: state_ = DriveState::kSwitchOnDisabled; break;
  }
}

int SimulatedCia402Drive::output_permille() const noexcept {
  if (state_ != DriveState::kOperationEnabled) return 0;
  const int limit = static_cast<int>(max_torque_permille_);
  const int t = target_torque_;
  return t > limit ? limit : (t < -limit ? -limit : t);
}

bool SimulatedCia402Drive::brake_engaged() const noexcept {
  return state_ != DriveState::kOperationEnabled || (digital_outputs_ & canopen::kDigitalOutputSetBrake) != 0;
}

void SimulatedCia402Drive::set_actual_values(std::int32_t position, std::int32_t velocity, std::int16_t torque,
                                             std::int32_t aux) noexcept {
  position_ = position;
  velocity_ = velocity;
  torque_actual_ = torque;
  aux_position_ = aux;
}

// ---- the CiA 406 encoder ---------------------------------------------------------------

SimulatedCia406Encoder::SimulatedCia406Encoder(std::uint8_t node_id, CanTransport& port,
                                               std::uint32_t counts_per_rev) noexcept
    : SimulatedCanopenNode(node_id, port, 0x00010000u | canopen::kProfileEncoder, kDeviceName),
      counts_per_rev_(counts_per_rev) {}

SimulatedCanopenNode::Lookup SimulatedCia406Encoder::app_object(std::uint16_t index, std::uint8_t sub,
                                                                ObjectInfo& info) const noexcept {
  if (index != od::kMeasuringUnitsPerRevolution && index != od::kPositionValue) return Lookup::kNoObject;
  if (sub != 0) return Lookup::kNoSubindex;
  info.size = 4;
  info.tx_mappable = index == od::kPositionValue;
  return Lookup::kFound;
}

std::uint32_t SimulatedCia406Encoder::app_read(std::uint16_t index, std::uint8_t) const noexcept {
  return index == od::kPositionValue ? position_ : counts_per_rev_;
}

std::uint32_t SimulatedCia406Encoder::app_write(std::uint16_t, std::uint8_t, std::uint32_t) noexcept {
  return canopen::kAbortReadOnly;
}

}  // namespace freewrist
