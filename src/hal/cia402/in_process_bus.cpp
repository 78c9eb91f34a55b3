#include "freewrist/hal/cia402/in_process_bus.hpp"

#include "freewrist/config_error.hpp"

namespace freewrist {

InProcessCanPort::InProcessCanPort(InProcessCanBus& bus, std::size_t capacity) : bus_(bus), ring_(capacity) {}

CanStatus InProcessCanPort::send(const CanFrame& frame) noexcept {
  const CanStatus status = bus_.broadcast(*this, frame);
  if (status == CanStatus::kOk) ++sent_;
  return status;
}

CanStatus InProcessCanPort::receive(CanFrame& frame) noexcept {
  if (bus_.bus_off()) return CanStatus::kBusOff;
  if (overflowed_) {
    overflowed_ = false;
    return CanStatus::kError;
  }
  if (count_ == 0) return CanStatus::kEmpty;
  frame = ring_[head_];
  head_ = (head_ + 1) % ring_.size();
  --count_;
  return CanStatus::kOk;
}

CanStatus InProcessCanPort::wait_readable(double) noexcept {
  if (bus_.bus_off()) return CanStatus::kBusOff;
  return count_ > 0 || overflowed_ ? CanStatus::kOk : CanStatus::kEmpty;
}

void InProcessCanPort::deliver(const CanFrame& frame) noexcept {
  ++received_;
  if (listener_ != nullptr) {
    listener_->on_can_frame(frame);
    return;
  }
  if (count_ == ring_.size()) {
    overflowed_ = true;
    ++overflows_;
    return;
  }
  ring_[(head_ + count_) % ring_.size()] = frame;
  ++count_;
}

InProcessCanPort& InProcessCanBus::add_port(std::size_t queue_capacity) {
  if (queue_capacity == 0) throw ConfigError("InProcessCanBus.add_port: queue_capacity must be > 0");
  ports_.push_back(std::unique_ptr<InProcessCanPort>(new InProcessCanPort(*this, queue_capacity)));
  return *ports_.back();
}

CanStatus InProcessCanBus::broadcast(const InProcessCanPort& from, const CanFrame& frame) noexcept {
  if (bus_off_) return CanStatus::kBusOff;
  if (frame.dlc > 8) return CanStatus::kError;
  // A listener answering within its delivery sends again: bounded, since a
  // device never answers its own answers, but guard against a loop anyway.
  if (depth_ > 16) return CanStatus::kError;
  ++depth_;
  ++frames_;
  for (const std::unique_ptr<InProcessCanPort>& port : ports_)
    if (port.get() != &from) port->deliver(frame);
  --depth_;
  return CanStatus::kOk;
}

}  // namespace freewrist
