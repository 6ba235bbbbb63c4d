#include "deploy/robot/links.h"

#include <sys/socket.h>

namespace packtree::deploy::robot {

using internal::Clock;

const std::vector<std::string> kStateOutputs = {"timestamp",     "actual_TCP_pose",
                                                "runtime_state", "safety_status",
                                                "robot_mode",    "output_int_register_0"};

Status SendProgram(const UrEndpoints& e, const std::string& script) {
  const std::string what = "secondary interface " + e.host + ":" + std::to_string(e.secondary_port);
  StatusOr<internal::Socket> s = internal::ConnectTcp(e.host, e.secondary_port, e.connect_timeout);
  if (!s.ok()) return IoError(what + ": " + s.status().message());
  PACKTREE_RETURN_IF_ERROR(internal::SendAll(s->fd(), script, Clock::now() + e.read_timeout, what));
  ::shutdown(s->fd(), SHUT_WR);
  // The controller streams its state on this port. Closing with unread data would reset the
  // connection, which may discard the end of the program before the controller read it, so
  // the stream is drained until the controller closes or for 100 ms.
  const auto linger = Clock::now() + std::chrono::milliseconds(100);
  std::string discard;
  while (internal::RecvSome(s->fd(), discard, linger, what).ok()) discard.clear();
  return Status::Ok();
}

Status DashboardClient::Connect(const UrEndpoints& e) {
  PACKTREE_RETURN_IF_ERROR(
      link_.Open("dashboard", e.host, e.dashboard_port, e.connect_timeout, e.read_timeout));
  StatusOr<std::string> greeting =
      internal::ReadLine(link_.socket.fd(), link_.buffer, Clock::now() + link_.timeout, link_.what);
  if (!greeting.ok()) {
    link_.socket.Close();
    return greeting.status();
  }
  if (greeting->rfind("Connected:", 0) != 0) {
    link_.socket.Close();
    return FailedPrecondition(link_.what + ": unexpected greeting '" + *greeting + "'");
  }
  return Status::Ok();
}

StatusOr<std::string> DashboardClient::Command(const std::string& command) {
  if (!link_.socket.is_open()) return IoError(link_.what + ": not connected");
  const auto deadline = Clock::now() + link_.timeout;
  Status sent = internal::SendAll(link_.socket.fd(), command + "\n", deadline, link_.what);
  StatusOr<std::string> reply =
      sent.ok() ? internal::ReadLine(link_.socket.fd(), link_.buffer, deadline, link_.what) : sent;
  if (!reply.ok()) link_.socket.Close();  // a half-read reply would desynchronise the next command
  return reply;
}

Status DashboardClient::Expect(const std::string& command, const std::string& reply_prefix) {
  PACKTREE_ASSIGN_OR_RETURN(std::string reply, Command(command));
  if (reply.rfind(reply_prefix, 0) != 0)
    return FailedPrecondition(link_.what + ": '" + command + "' answered '" + reply + "'");
  return Status::Ok();
}

StatusOr<std::string> DashboardClient::Value(const std::string& command,
                                             const std::string& reply_prefix) {
  PACKTREE_ASSIGN_OR_RETURN(std::string reply, Command(command));
  if (reply.rfind(reply_prefix, 0) != 0)
    return FailedPrecondition(link_.what + ": '" + command + "' answered '" + reply + "'");
  return reply.substr(reply_prefix.size());
}

Status DashboardClient::PowerOn() { return Expect("power on", "Powering on"); }
Status DashboardClient::BrakeRelease() { return Expect("brake release", "Brake releasing"); }
Status DashboardClient::Play() { return Expect("play", "Starting program"); }
Status DashboardClient::Stop() { return Expect("stop", "Stopped"); }
Status DashboardClient::UnlockProtectiveStop() {
  return Expect("unlock protective stop", "Protective stop releasing");
}
StatusOr<std::string> DashboardClient::ProgramState() { return Value("programState", ""); }
StatusOr<std::string> DashboardClient::RobotMode() { return Value("robotmode", "Robotmode: "); }
StatusOr<std::string> DashboardClient::SafetyStatus() {
  return Value("safetystatus", "Safetystatus: ");
}

StatusOr<rtde::Package> RtdeClient::NextPackage() {
  const auto deadline = Clock::now() + link_.timeout;
  rtde::Package p;
  while (true) {
    StatusOr<bool> got = rtde::TakePackage(link_.buffer, &p);
    if (!got.ok()) return got.status();
    if (*got) return p;
    const Status read = internal::RecvSome(link_.socket.fd(), link_.buffer, deadline, link_.what);
    if (!read.ok()) {
      link_.socket.Close();
      return read;
    }
  }
}

StatusOr<rtde::Package> RtdeClient::Request(uint8_t type, const std::string& payload) {
  PACKTREE_RETURN_IF_ERROR(internal::SendAll(link_.socket.fd(), rtde::Encode(type, payload),
                                             Clock::now() + link_.timeout, link_.what));
  while (true) {
    PACKTREE_ASSIGN_OR_RETURN(rtde::Package p, NextPackage());
    if (p.type == type) return p;
    if (p.type != rtde::kTextMessage && p.type != rtde::kDataPackage)
      return DataLoss(link_.what + ": reply of type '" + std::string(1, static_cast<char>(p.type)) +
                      "' to a request of type '" + std::string(1, static_cast<char>(type)) + "'");
  }
}

Status RtdeClient::Connect(const UrEndpoints& e) {
  PACKTREE_RETURN_IF_ERROR(
      link_.Open("RTDE", e.host, e.rtde_port, e.connect_timeout, e.read_timeout));
  PACKTREE_ASSIGN_OR_RETURN(
      rtde::Package version,
      Request(rtde::kRequestProtocolVersion, rtde::ProtocolVersionRequest(rtde::kProtocolVersion)));
  PACKTREE_ASSIGN_OR_RETURN(bool accepted, rtde::ParseAcceptedReply(version.payload));
  if (!accepted) return FailedPrecondition(link_.what + ": protocol version 2 refused");
  PACKTREE_ASSIGN_OR_RETURN(
      rtde::Package setup,
      Request(rtde::kSetupOutputs, rtde::SetupOutputsRequest(e.rtde_frequency, kStateOutputs)));
  StatusOr<rtde::Recipe> recipe = rtde::ParseSetupOutputsReply(setup.payload, kStateOutputs);
  if (!recipe.ok()) return FailedPrecondition(link_.what + ": " + recipe.status().message());
  recipe_ = *recipe;
  PACKTREE_ASSIGN_OR_RETURN(rtde::Package start, Request(rtde::kStart, ""));
  PACKTREE_ASSIGN_OR_RETURN(bool started, rtde::ParseAcceptedReply(start.payload));
  if (!started) return FailedPrecondition(link_.what + ": start refused");
  return Status::Ok();
}

StatusOr<RobotState> RtdeClient::Decode(const rtde::Package& p) const {
  PACKTREE_ASSIGN_OR_RETURN(rtde::DataPackage d, rtde::DecodeData(recipe_, p.payload));
  const auto& v = d.values;  // in kStateOutputs order
  RobotState s;
  s.timestamp = v[0][0];
  s.actual_tcp = {v[1][0], v[1][1], v[1][2], v[1][3], v[1][4], v[1][5]};
  s.runtime_state = static_cast<int>(v[2][0]);
  s.safety_status = static_cast<int>(v[3][0]);
  s.robot_mode = static_cast<int>(v[4][0]);
  s.marker = static_cast<int>(v[5][0]);
  return s;
}

StatusOr<RobotState> RtdeClient::ReadState() {
  if (!link_.socket.is_open()) return IoError(link_.what + ": not connected");
  while (true) {
    PACKTREE_ASSIGN_OR_RETURN(rtde::Package p, NextPackage());
    if (p.type == rtde::kDataPackage) return Decode(p);
  }
}

StatusOr<RobotState> RtdeClient::ReadLatestState() {
  PACKTREE_ASSIGN_OR_RETURN(RobotState latest, ReadState());
  while (true) {
    rtde::Package p;
    PACKTREE_ASSIGN_OR_RETURN(bool complete, rtde::TakePackage(link_.buffer, &p));
    if (complete) {
      if (p.type != rtde::kDataPackage) continue;
      PACKTREE_ASSIGN_OR_RETURN(latest, Decode(p));
      continue;
    }
    StatusOr<bool> more = internal::RecvIfReady(link_.socket.fd(), link_.buffer, link_.what);
    if (!more.ok()) link_.socket.Close();
    PACKTREE_ASSIGN_OR_RETURN(bool arrived, std::move(more));
    if (!arrived) return latest;
  }
}

void UrRobot::StopSafely() {
  if (dashboard_.connected() && dashboard_.Stop().ok()) return;
  DashboardClient fresh;
  if (fresh.Connect(endpoints_).ok()) (void)fresh.Stop();
}

Status UrRobot::Connect() {
  PACKTREE_RETURN_IF_ERROR(dashboard_.Connect(endpoints_));
  return rtde_.Connect(endpoints_);
}

}  // namespace packtree::deploy::robot
