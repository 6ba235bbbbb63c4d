// Test support for files: a fresh temporary directory, a whole file as bytes.
#pragma once

#include <string>

namespace packtree::model::testing {

// Reads a whole file into a string ("" when missing).
std::string ReadBytes(const std::string& path);
// A fresh, empty directory under the test temp dir.
std::string TempDir(const std::string& name);

}  // namespace packtree::model::testing
