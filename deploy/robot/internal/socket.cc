#include "deploy/robot/internal/socket.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace packtree::deploy::robot::internal {
namespace {

int MillisLeft(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
  return left.count() < 0 ? 0 : static_cast<int>(std::min<int64_t>(left.count(), 1 << 30));
}

// Polls `fd` for `events` until the deadline: 1 ready, 0 timed out, -1 error.
int WaitFor(int fd, short events, Clock::time_point deadline) {
  while (true) {
    pollfd p{fd, events, 0};
    const int r = ::poll(&p, 1, MillisLeft(deadline));
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) return -1;
    return r == 0 ? 0 : 1;
  }
}

std::string Errno() { return std::strerror(errno); }

}  // namespace

Socket& Socket::operator=(Socket&& other) noexcept {
  if (this != &other) {
    Close();
    fd_ = other.fd_;
    other.fd_ = -1;
  }
  return *this;
}

void Socket::Close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

StatusOr<Socket> ConnectTcp(const std::string& host, int port, std::chrono::milliseconds timeout) {
  const std::string what = host + ":" + std::to_string(port);
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  if (::getaddrinfo(host.c_str(), std::to_string(port).c_str(), &hints, &found) != 0 || !found)
    return IoError(what + ": cannot resolve the host");
  Socket s(::socket(found->ai_family, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  if (!s.is_open()) {
    ::freeaddrinfo(found);
    return IoError(what + ": socket: " + Errno());
  }
  const int r = ::connect(s.fd(), found->ai_addr, found->ai_addrlen);
  ::freeaddrinfo(found);
  if (r != 0 && errno != EINPROGRESS) return IoError(what + ": connect: " + Errno());
  if (r != 0) {
    const int ready = WaitFor(s.fd(), POLLOUT, Clock::now() + timeout);
    if (ready == 0)
      return IoError(what + ": connect timed out after " + std::to_string(timeout.count()) + " ms");
    int err = 0;
    socklen_t len = sizeof(err);
    ::getsockopt(s.fd(), SOL_SOCKET, SO_ERROR, &err, &len);
    if (ready < 0 || err != 0)
      return IoError(what + ": connect: " + std::strerror(err != 0 ? err : errno));
  }
  const int one = 1;
  ::setsockopt(s.fd(), IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
  return s;
}

Status Link::Open(const std::string& name, const std::string& host, int port,
                  std::chrono::milliseconds connect_timeout,
                  std::chrono::milliseconds read_timeout) {
  what = name + " " + host + ":" + std::to_string(port);
  timeout = read_timeout;
  buffer.clear();
  StatusOr<Socket> s = ConnectTcp(host, port, connect_timeout);
  if (!s.ok()) return IoError(name + ": " + s.status().message());
  socket = std::move(*s);
  return Status::Ok();
}

StatusOr<Socket> ListenTcp(const std::string& address, int port, int* bound_port) {
  const std::string what = address + ":" + std::to_string(port);
  Socket s(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  if (!s.is_open()) return IoError(what + ": socket: " + Errno());
  const int one = 1;
  ::setsockopt(s.fd(), SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  if (::inet_pton(AF_INET, address.c_str(), &addr.sin_addr) != 1)
    return InvalidArgument(what + ": not an IPv4 address");
  if (::bind(s.fd(), reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0)
    return IoError(what + ": bind: " + Errno());
  if (::listen(s.fd(), 8) != 0) return IoError(what + ": listen: " + Errno());
  socklen_t len = sizeof(addr);
  ::getsockname(s.fd(), reinterpret_cast<sockaddr*>(&addr), &len);
  *bound_port = ntohs(addr.sin_port);
  return s;
}

Status SendAll(int fd, std::string_view data, Clock::time_point deadline, const std::string& what) {
  size_t sent = 0;
  while (sent < data.size()) {
    const ssize_t n = ::send(fd, data.data() + sent, data.size() - sent, MSG_NOSIGNAL);
    if (n > 0) {
      sent += static_cast<size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      const int ready = WaitFor(fd, POLLOUT, deadline);
      if (ready == 0) return IoError(what + ": send timed out");
      if (ready < 0) return IoError(what + ": send: " + Errno());
      continue;
    }
    return IoError(what + ": connection lost while sending (" + Errno() + ")");
  }
  return Status::Ok();
}

Status RecvSome(int fd, std::string& buffer, Clock::time_point deadline, const std::string& what) {
  while (true) {
    char chunk[4096];
    const ssize_t n = ::recv(fd, chunk, sizeof(chunk), MSG_DONTWAIT);
    if (n > 0) {
      buffer.append(chunk, static_cast<size_t>(n));
      return Status::Ok();
    }
    if (n == 0) return IoError(what + ": connection closed by the peer");
    if (errno == EINTR) continue;
    if (errno != EAGAIN && errno != EWOULDBLOCK)
      return IoError(what + ": connection lost (" + Errno() + ")");
    const int ready = WaitFor(fd, POLLIN, deadline);
    if (ready == 0) return IoError(what + ": read timed out");
    if (ready < 0) return IoError(what + ": poll: " + Errno());
  }
}

StatusOr<bool> RecvIfReady(int fd, std::string& buffer, const std::string& what) {
  pollfd p{fd, POLLIN, 0};
  if (::poll(&p, 1, 0) <= 0) return false;
  PACKTREE_RETURN_IF_ERROR(RecvSome(fd, buffer, Clock::now(), what));
  return true;
}

bool TakeLine(std::string& buffer, std::string* line) {
  const size_t end = buffer.find('\n');
  if (end == std::string::npos) return false;
  size_t len = end;
  if (len > 0 && buffer[len - 1] == '\r') --len;
  line->assign(buffer, 0, len);
  buffer.erase(0, end + 1);
  return true;
}

StatusOr<std::string> ReadLine(int fd, std::string& buffer, Clock::time_point deadline,
                               const std::string& what) {
  std::string line;
  while (!TakeLine(buffer, &line)) PACKTREE_RETURN_IF_ERROR(RecvSome(fd, buffer, deadline, what));
  return line;
}

}  // namespace packtree::deploy::robot::internal
