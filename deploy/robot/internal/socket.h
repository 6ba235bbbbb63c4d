// POSIX TCP helpers of the UR links and the fake controller: every read and write has a
// deadline, a closed or failed connection is an IoError Status (never a hang, never SIGPIPE).
#pragma once

#include <chrono>
#include <string>
#include <string_view>

#include "core/status.h"

namespace packtree::deploy::robot::internal {

using Clock = std::chrono::steady_clock;

// An owned file descriptor (closed on destruction).
class Socket {
 public:
  Socket() = default;
  explicit Socket(int fd) : fd_(fd) {}
  Socket(Socket&& other) noexcept : fd_(other.fd_) { other.fd_ = -1; }
  Socket& operator=(Socket&& other) noexcept;
  Socket(const Socket&) = delete;
  Socket& operator=(const Socket&) = delete;
  ~Socket() { Close(); }
  int fd() const { return fd_; }
  bool is_open() const { return fd_ >= 0; }
  void Close();

 private:
  int fd_ = -1;
};

// One client connection of a link: the socket, what has been received but not used, the name
// for messages ("dashboard HOST:PORT") and the read timeout.
struct Link {
  Socket socket;
  std::string buffer, what;
  std::chrono::milliseconds timeout{1000};
  // Connects to host:port, naming the link `name` in every message.
  Status Open(const std::string& name, const std::string& host, int port,
              std::chrono::milliseconds connect_timeout, std::chrono::milliseconds read_timeout);
};

// Connects to host:port (numeric or resolvable name) within `timeout`.
StatusOr<Socket> ConnectTcp(const std::string& host, int port, std::chrono::milliseconds timeout);
// Listens on `address`:port (port 0: an ephemeral one); `*bound_port` gets the port.
StatusOr<Socket> ListenTcp(const std::string& address, int port, int* bound_port);

// Writes all of `data` before `deadline`; `what` names the link in the message.
Status SendAll(int fd, std::string_view data, Clock::time_point deadline, const std::string& what);
// Appends at least one byte to `buffer` before `deadline`; IoError on timeout, close or error.
Status RecvSome(int fd, std::string& buffer, Clock::time_point deadline, const std::string& what);
// Appends what has already arrived, without waiting: false when nothing has, IoError when the
// connection is closed or failed.
StatusOr<bool> RecvIfReady(int fd, std::string& buffer, const std::string& what);
// One '\n'-terminated line (without "\r\n"), reading into `buffer` as needed; what follows the
// line stays in `buffer`.
StatusOr<std::string> ReadLine(int fd, std::string& buffer, Clock::time_point deadline,
                               const std::string& what);
// Takes the first line out of `buffer` if it has a complete one.
bool TakeLine(std::string& buffer, std::string* line);

}  // namespace packtree::deploy::robot::internal
