#include <unistd.h>

#include <cstdio>
#include <filesystem>

#include "tools/cli_common.h"

namespace packtree::cli {

int Fail(const Status& status) {
  std::fprintf(stderr, "packtree: %s\n", status.message().c_str());
  return 1;
}

Status MakeFolder(const std::string& path, const std::string& option) {
  std::error_code ec;
  std::filesystem::create_directories(path, ec);
  if (ec || !std::filesystem::is_directory(path, ec))
    return IoError(option + " " + path + ": cannot create the folder");
  return Status::Ok();
}

Progress::Progress(std::string label, int64_t total)
    : label_(std::move(label)), total_(total), tty_(isatty(fileno(stderr)) != 0) {
  start_ = last_ = std::chrono::steady_clock::now();
}

void Progress::Update(int64_t done) {
  if (!tty_) return;
  const auto now = std::chrono::steady_clock::now();
  if (done < total_ && now - last_ < std::chrono::milliseconds(200)) return;
  last_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double frac = total_ > 0 ? static_cast<double>(done) / total_ : 1.0;
  const double eta = frac > 0 ? elapsed * (1.0 - frac) / frac : 0.0;
  const int width = 30, filled = static_cast<int>(frac * width);
  std::string bar(filled, '#');
  bar.resize(width, '.');
  std::fprintf(stderr, "\r%s [%s] %3d%% %lld/%lld  %.1fs elapsed, ETA %.1fs %s ", label_.c_str(),
               bar.c_str(), static_cast<int>(frac * 100), static_cast<long long>(done),
               static_cast<long long>(total_), elapsed, eta, suffix_.c_str());
  std::fflush(stderr);
}

void Progress::Finish() {
  if (!tty_) return;
  Update(total_);
  std::fprintf(stderr, "\n");
}

}  // namespace packtree::cli
