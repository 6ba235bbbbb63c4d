#include "deploy/robot/fake_controller.h"

#include <poll.h>
#include <sys/socket.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>

#include "core/formats.h"
#include "deploy/robot/urscript.h"

namespace packtree::deploy::robot {

using internal::Clock;
using internal::Socket;

namespace {

constexpr auto kSendTimeout = std::chrono::milliseconds(50);

enum class Port { kSecondary, kDashboard, kRtde };

struct Connection {
  Port port;
  Socket socket;
  std::string in;
  // Secondary: the program being received (after its "def" line).
  bool in_program = false;
  std::string program;
  // RTDE: the output recipe and the stream.
  rtde::Recipe recipe;
  bool has_recipe = false, streaming = false;
  std::chrono::nanoseconds period{8000000};
  Clock::time_point next_send;
};

// RTDE type of an output the fake has ("" when it has not).
std::string OutputType(const std::string& name) {
  static const std::map<std::string, std::string> kOutputs = {
      {"timestamp", "DOUBLE"},         {"actual_TCP_pose", "VECTOR6D"},
      {"target_TCP_pose", "VECTOR6D"}, {"runtime_state", "UINT32"},
      {"safety_status", "INT32"},      {"safety_mode", "INT32"},
      {"robot_mode", "INT32"},         {"output_int_register_0", "INT32"}};
  const auto it = kOutputs.find(name);
  return it == kOutputs.end() ? "" : it->second;
}

const char* RobotModeName(int mode) {
  switch (mode) {
    case kRobotModePowerOff:
      return "POWER_OFF";
    case kRobotModeIdle:
      return "IDLE";
    default:
      return "RUNNING";
  }
}

}  // namespace

ProgramSummary ParseUrScript(const std::string& text) {
  ProgramSummary p;
  size_t start = 0;
  while (start < text.size()) {
    size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(start, end - start);
    start = end + 1;
    const size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos) continue;
    line.erase(0, first);
    double v[6];
    int marker;
    char name[128];
    if (std::sscanf(line.c_str(), "def %127[A-Za-z0-9_]", name) == 1) {
      if (p.name.empty()) p.name = name;
    } else if ((line.rfind("movej(p[", 0) == 0 || line.rfind("movel(p[", 0) == 0) &&
               std::sscanf(line.c_str() + 8, "%lf , %lf , %lf , %lf , %lf , %lf", &v[0], &v[1],
                           &v[2], &v[3], &v[4], &v[5]) == 6) {
      p.targets.push_back({v[0], v[1], v[2], v[3], v[4], v[5]});
    } else if (std::sscanf(line.c_str(), "write_output_integer_register(%*d , %d )", &marker) ==
               1) {
      p.marker = marker;
    }
  }
  return p;
}

struct FakeController::Impl {
  FakeControllerOptions options;
  Socket listeners[3];
  int ports[3] = {0, 0, 0};
  std::vector<Connection> connections;
  Clock::time_point started = Clock::now();

  mutable std::mutex mu;  // guards everything below (the server thread and the getters)
  std::vector<std::string> programs, commands;
  Fault pending_fault = Fault::kNone;
  int robot_mode = kRobotModeRunning;
  int safety_status = kSafetyNormal;
  UrPose tcp;
  int marker = 0;
  int completed = 0;
  // The running program.
  bool running = false;
  std::string program_name;
  ProgramSummary current;
  std::string last_program;  // "play" restarts it
  Fault fault = Fault::kNone;
  UrPose from;
  Clock::time_point begin, finish;

  void StartProgram(const std::string& text, Clock::time_point now) {
    current = ParseUrScript(text);
    program_name = current.name;
    last_program = text;
    if (robot_mode != kRobotModeRunning || safety_status != kSafetyNormal) return;  // not started
    running = true;
    fault = pending_fault;
    pending_fault = Fault::kNone;
    from = tcp;
    begin = now;
    finish = now + options.motion_duration;
  }

  UrPose PoseAt(double t) const {
    if (current.targets.empty()) return from;
    const UrPose& to = current.targets.back();
    auto mix = [t](double a, double b) { return a + (b - a) * t; };
    return {mix(from.x, to.x),   mix(from.y, to.y),   mix(from.z, to.z),
            mix(from.rx, to.rx), mix(from.ry, to.ry), mix(from.rz, to.rz)};
  }

  // Advances the simulated motion; returns true when every connection must be dropped.
  bool Tick(Clock::time_point now) {
    if (!running) return false;
    const double total = std::chrono::duration<double>(finish - begin).count();
    const double t =
        total <= 0 ? 1.0
                   : std::min(1.0, std::chrono::duration<double>(now - begin).count() / total);
    if (fault == Fault::kTimeout) {
      tcp = PoseAt(std::min(t, 0.5));  // stuck halfway, forever playing
      return false;
    }
    if ((fault == Fault::kProtectiveStop || fault == Fault::kDropConnection) && t >= 0.5) {
      tcp = PoseAt(0.5);
      running = false;
      if (fault == Fault::kProtectiveStop) safety_status = kSafetyProtectiveStop;
      return fault == Fault::kDropConnection;
    }
    tcp = PoseAt(t);
    if (t >= 1.0) {
      running = false;
      marker = current.marker;
      ++completed;
    }
    return false;
  }

  std::string DashboardReply(const std::string& command, Clock::time_point now) {
    if (command == "power on") {
      if (robot_mode == kRobotModePowerOff) robot_mode = kRobotModeIdle;
      return "Powering on";
    }
    if (command == "power off") {
      robot_mode = kRobotModePowerOff;
      running = false;
      return "Powering off";
    }
    if (command == "brake release") {
      if (robot_mode == kRobotModePowerOff) return "Failed to execute: brake release";
      robot_mode = kRobotModeRunning;
      return "Brake releasing";
    }
    if (command == "play") {
      if (running || last_program.empty() || robot_mode != kRobotModeRunning ||
          safety_status != kSafetyNormal)
        return "Failed to execute: play";
      StartProgram(last_program, now);
      return "Starting program";
    }
    if (command == "stop") {
      running = false;
      return "Stopped";
    }
    if (command == "unlock protective stop") {
      if (safety_status != kSafetyProtectiveStop)
        return "Failed to execute: unlock protective stop";
      safety_status = kSafetyNormal;
      return "Protective stop releasing";
    }
    if (command == "programState") {
      const std::string name = program_name.empty() ? "<unnamed>" : program_name;
      return std::string(running ? "PLAYING " : "STOPPED ") + name;
    }
    if (command == "robotmode") return std::string("Robotmode: ") + RobotModeName(robot_mode);
    if (command == "safetystatus")
      return safety_status == kSafetyNormal ? "Safetystatus: NORMAL"
                                            : "Safetystatus: PROTECTIVE_STOP";
    if (command == "close safety popup") return "closing safety popup";
    return "could not understand: '" + command + "'";
  }

  std::array<double, 6> OutputValue(const std::string& name, Clock::time_point now) const {
    std::array<double, 6> v{};
    if (name == "timestamp") {
      v[0] = std::chrono::duration<double>(now - started).count();
    } else if (name == "actual_TCP_pose" || name == "target_TCP_pose") {
      const UrPose& p = name == "target_TCP_pose" && running && !current.targets.empty()
                            ? current.targets.back()
                            : tcp;
      v = {p.x, p.y, p.z, p.rx, p.ry, p.rz};
    } else if (name == "runtime_state") {
      v[0] = running ? kRuntimePlaying : kRuntimeStopped;
    } else if (name == "safety_status" || name == "safety_mode") {
      v[0] = safety_status;
    } else if (name == "robot_mode") {
      v[0] = robot_mode;
    } else if (name == "output_int_register_0") {
      v[0] = marker;
    }
    return v;
  }

  // Handles what arrived on `c`; returns false when the connection must be closed.
  bool Handle(Connection& c, Clock::time_point now) {
    const auto deadline = now + kSendTimeout;
    const std::string what = "fake controller client";
    if (c.port == Port::kDashboard) {
      std::string line;
      while (internal::TakeLine(c.in, &line)) {
        commands.push_back(line);
        if (line == "quit") return false;
        if (!internal::SendAll(c.socket.fd(), DashboardReply(line, now) + "\n", deadline, what)
                 .ok())
          return false;
      }
      return true;
    }
    if (c.port == Port::kSecondary) {
      std::string line;
      while (internal::TakeLine(c.in, &line)) {
        if (!c.in_program) {
          if (line.rfind("def ", 0) != 0) continue;  // only def ... end blocks are programs
          c.in_program = true;
          c.program.clear();
        }
        c.program += line + "\n";
        if (line.find_last_not_of(" \t") == 2 && line.rfind("end", 0) == 0) {
          c.in_program = false;
          programs.push_back(c.program);
          if (!options.record_dir.empty()) {
            char file[64];
            std::snprintf(file, sizeof(file), "/program_%04zu.script", programs.size());
            (void)WriteFileAtomically(options.record_dir + file, c.program);
          }
          StartProgram(c.program, now);
        }
      }
      return true;
    }
    rtde::Package p;
    while (true) {
      StatusOr<bool> got = rtde::TakePackage(c.in, &p);
      if (!got.ok()) return false;
      if (!*got) return true;
      std::string reply;
      if (p.type == rtde::kRequestProtocolVersion) {
        StatusOr<uint16_t> v = rtde::ParseProtocolVersionRequest(p.payload);
        reply = rtde::AcceptedReply(v.ok() && *v == rtde::kProtocolVersion);
      } else if (p.type == rtde::kGetUrControlVersion) {
        reply = std::string("\0\0\0\5\0\0\0\13\0\0\0\0\0\0\0\0", 16);  // 5.11.0.0
      } else if (p.type == rtde::kSetupOutputs) {
        StatusOr<rtde::SetupOutputs> setup = rtde::ParseSetupOutputsRequest(p.payload);
        if (!setup.ok()) return false;
        std::vector<std::string> types;
        for (const auto& name : setup->names) {
          const std::string t = OutputType(name);
          types.push_back(t.empty() ? "NOT_FOUND" : t);
        }
        reply = rtde::SetupOutputsReply(1, types);
        StatusOr<rtde::Recipe> recipe = rtde::ParseSetupOutputsReply(reply, setup->names);
        c.has_recipe = recipe.ok();
        if (c.has_recipe) c.recipe = *recipe;
        const double hz = std::min(500.0, std::max(1.0, setup->frequency));
        c.period = std::chrono::nanoseconds(static_cast<int64_t>(1e9 / hz));
      } else if (p.type == rtde::kSetupInputs) {
        reply = rtde::SetupOutputsReply(0, {"NOT_FOUND"});
      } else if (p.type == rtde::kStart) {
        c.streaming = c.has_recipe;
        c.next_send = now;
        reply = rtde::AcceptedReply(c.streaming);
      } else if (p.type == rtde::kPause) {
        c.streaming = false;
        reply = rtde::AcceptedReply(true);
      } else {
        continue;
      }
      if (!internal::SendAll(c.socket.fd(), rtde::Encode(p.type, reply), deadline, what).ok())
        return false;
    }
  }

  // Sends the data packages that are due; returns false when the client is gone.
  bool Publish(Connection& c, Clock::time_point now) {
    if (c.port != Port::kRtde || !c.streaming || now < c.next_send) return true;
    c.next_send = std::max(c.next_send + c.period, now);
    rtde::DataPackage data;
    data.recipe_id = c.recipe.id;
    for (const auto& name : c.recipe.names) data.values.push_back(OutputValue(name, now));
    return internal::SendAll(c.socket.fd(),
                             rtde::Encode(rtde::kDataPackage, rtde::EncodeData(c.recipe, data)),
                             now + kSendTimeout, "fake controller client")
        .ok();
  }
};

StatusOr<std::unique_ptr<FakeController>> FakeController::Start(
    const FakeControllerOptions& options) {
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->tcp = options.initial_tcp;
  impl->robot_mode = options.powered ? kRobotModeRunning : kRobotModePowerOff;
  const int wanted[3] = {options.secondary_port, options.dashboard_port, options.rtde_port};
  for (int i = 0; i < 3; ++i) {
    StatusOr<Socket> s = internal::ListenTcp(options.address, wanted[i], &impl->ports[i]);
    if (!s.ok()) return Status(s.status().code(), "fake controller: " + s.status().message());
    impl->listeners[i] = std::move(*s);
  }
  std::unique_ptr<FakeController> fake(new FakeController(std::move(impl)));
  fake->thread_ = std::thread([f = fake.get()] { f->Run(); });
  return fake;
}

FakeController::FakeController(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

FakeController::~FakeController() { Shutdown(); }

void FakeController::Shutdown() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  impl_->connections.clear();
  for (auto& l : impl_->listeners) l.Close();
}

void FakeController::Run() {
  Impl& m = *impl_;
  while (!stop_) {
    std::vector<pollfd> fds;
    for (auto& l : m.listeners) fds.push_back({l.fd(), POLLIN, 0});
    for (auto& c : m.connections) fds.push_back({c.socket.fd(), POLLIN, 0});
    ::poll(fds.data(), fds.size(), 1);  // 1 ms: the motion clock and the RTDE stream's tick
    const auto now = Clock::now();
    std::lock_guard<std::mutex> lock(m.mu);
    for (int i = 0; i < 3; ++i) {
      if (!(fds[i].revents & POLLIN)) continue;
      const int fd = ::accept4(m.listeners[i].fd(), nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) continue;
      Connection c;
      c.port = static_cast<Port>(i);
      c.socket = Socket(fd);
      if (c.port == Port::kDashboard &&
          !internal::SendAll(fd, "Connected: Universal Robots Dashboard Server\n",
                             now + kSendTimeout, "fake dashboard")
               .ok())
        continue;
      m.connections.push_back(std::move(c));
    }
    std::vector<bool> keep(m.connections.size(), true);
    for (size_t k = 0; k + 3 < fds.size(); ++k) {
      if (!(fds[k + 3].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      Connection& c = m.connections[k];
      char chunk[4096];
      const ssize_t n = ::recv(c.socket.fd(), chunk, sizeof(chunk), MSG_DONTWAIT);
      if (n <= 0) {
        keep[k] = false;  // closed (a partial program on the secondary link is dropped)
        continue;
      }
      c.in.append(chunk, static_cast<size_t>(n));
      keep[k] = m.Handle(c, now);
    }
    const bool drop_all = m.Tick(now);
    for (size_t k = 0; k < m.connections.size(); ++k)
      if (drop_all || (keep[k] && !m.Publish(m.connections[k], now))) keep[k] = false;
    std::vector<Connection> alive;
    for (size_t k = 0; k < m.connections.size(); ++k)
      if (keep[k]) alive.push_back(std::move(m.connections[k]));
    m.connections = std::move(alive);
  }
}

UrEndpoints FakeController::endpoints() const {
  UrEndpoints e;
  e.host = impl_->options.address;
  e.secondary_port = impl_->ports[0];
  e.dashboard_port = impl_->ports[1];
  e.rtde_port = impl_->ports[2];
  return e;
}

void FakeController::InjectFault(Fault fault) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  impl_->pending_fault = fault;
}

std::vector<std::string> FakeController::programs() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->programs;
}

std::vector<std::string> FakeController::dashboard_commands() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->commands;
}

RobotState FakeController::state() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  RobotState s;
  s.actual_tcp = impl_->tcp;
  s.runtime_state = impl_->running ? kRuntimePlaying : kRuntimeStopped;
  s.safety_status = impl_->safety_status;
  s.robot_mode = impl_->robot_mode;
  s.marker = impl_->marker;
  return s;
}

int FakeController::completed_programs() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->completed;
}

}  // namespace packtree::deploy::robot
