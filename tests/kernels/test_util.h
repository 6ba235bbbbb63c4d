// Shared helpers for the kernels tests: random fills, closeness checks, central finite
// differences, and the fixture reader for tests/testdata/kernels/*.txt.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "core/random.h"

namespace packtree::kernels::testing {

// The sizes that cross vector-width tails (issue 5).
inline const std::vector<int>& TailSizes() {
  static const std::vector<int> sizes = {1, 3, 7, 8, 9, 15, 16, 17, 31, 32, 33, 64, 131};
  return sizes;
}

template <typename T>
std::vector<T> RandomVector(size_t n, Rng& rng, double scale = 1.0) {
  std::vector<T> v(n);
  for (auto& x : v) x = static_cast<T>(scale * (2.0 * rng.NextDouble() - 1.0));
  return v;
}

// |a - b| <= atol + rtol * max(|a|, |b|) for every element; reports the first few misses.
template <typename A, typename B>
void ExpectAllClose(const A* a, const B* b, size_t n, double rtol, double atol,
                    const std::string& what) {
  int misses = 0;
  for (size_t i = 0; i < n; ++i) {
    const double x = static_cast<double>(a[i]), y = static_cast<double>(b[i]);
    const double tol = atol + rtol * std::max(std::fabs(x), std::fabs(y));
    if (x != y && !(std::fabs(x - y) <= tol)) {  // x == y also matches equal infinities
      if (++misses <= 5) {
        ADD_FAILURE() << what << "[" << i << "]: " << x << " vs " << y << " (tol " << tol << ")";
      }
    }
  }
  EXPECT_EQ(misses, 0) << what << ": " << misses << " of " << n << " elements differ";
}

template <typename A, typename B>
void ExpectAllClose(const std::vector<A>& a, const std::vector<B>& b, double rtol, double atol,
                    const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  ExpectAllClose(a.data(), b.data(), a.size(), rtol, atol, what);
}

template <typename T>
void ExpectBitwiseEqual(const T* a, const T* b, size_t n, const std::string& what) {
  int misses = 0;
  for (size_t i = 0; i < n; ++i) {
    if (std::memcmp(&a[i], &b[i], sizeof(T)) != 0 && ++misses <= 5) {
      ADD_FAILURE() << what << "[" << i << "]: " << a[i] << " vs " << b[i];
    }
  }
  EXPECT_EQ(misses, 0) << what;
}

// Checks analytic[i] against the central difference of `loss` in x[i] for every i (or every
// `stride`-th i). `loss` reads x. Tolerance: |fd - an| <= atol + rtol * max(|fd|, |an|).
inline void CheckGradient(const std::function<double()>& loss, double* x, const double* analytic,
                          size_t n, const std::string& what, double h = 1e-6, double rtol = 1e-5,
                          double atol = 1e-8, size_t stride = 1) {
  int misses = 0;
  size_t checked = 0;
  for (size_t i = 0; i < n; i += stride) {
    const double saved = x[i];
    x[i] = saved + h;
    const double lp = loss();
    x[i] = saved - h;
    const double lm = loss();
    x[i] = saved;
    const double fd = (lp - lm) / (2 * h);
    const double tol = atol + rtol * std::max(std::fabs(fd), std::fabs(analytic[i]));
    ++checked;
    if (!(std::fabs(fd - analytic[i]) <= tol) && ++misses <= 5) {
      ADD_FAILURE() << what << "[" << i << "]: finite difference " << fd << " vs analytic "
                    << analytic[i];
    }
  }
  EXPECT_GT(checked, 0u) << what;
  EXPECT_EQ(misses, 0) << what << ": " << misses << " of " << checked << " entries differ";
}

// A fixture file: lines "name n v1 ... vn" (whitespace separated, '#' starts a comment line).
class Fixture {
 public:
  static std::string Path(const std::string& file) {
    const char* root = std::getenv("PACKTREE_SOURCE_DIR");
    return std::string(root ? root : ".") + "/tests/testdata/kernels/" + file;
  }
  bool Load(const std::string& file) {
    std::ifstream in(Path(file));
    if (!in) return false;
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#') continue;
      std::istringstream ss(line);
      std::string name;
      size_t n = 0;
      ss >> name >> n;
      std::vector<double> v(n);
      for (auto& x : v) ss >> x;
      if (!ss) return false;
      values_[name] = std::move(v);
    }
    return true;
  }
  bool Has(const std::string& name) const { return values_.count(name) > 0; }
  const std::vector<double>& Get(const std::string& name) const {
    auto it = values_.find(name);
    if (it == values_.end()) {
      ADD_FAILURE() << "fixture has no entry " << name;
      static const std::vector<double> empty;
      return empty;
    }
    return it->second;
  }
  template <typename T>
  std::vector<T> GetAs(const std::string& name) const {
    const auto& v = Get(name);
    return std::vector<T>(v.begin(), v.end());
  }
  const std::map<std::string, std::vector<double>>& all() const { return values_; }

 private:
  std::map<std::string, std::vector<double>> values_;
};

}  // namespace packtree::kernels::testing
