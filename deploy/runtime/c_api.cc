// deploy/packtree_deploy.h over deploy::Runtime: status codes and messages, no exception or abort
// across the C boundary (every entry point catches everything).
#include <cstdio>
#include <cstring>
#include <exception>
#include <memory>
#include <new>
#include <string>

#include "deploy/packtree_deploy.h"
#include "deploy/runtime/runtime.h"

struct pt_handle {
  std::unique_ptr<packtree::deploy::Runtime> runtime;
  std::string error;  // the last failed call's message
};

namespace {

using packtree::Status;
using packtree::StatusCode;

// Copies `s` into buf (len bytes, NUL-terminated, cut to fit); nothing when buf is null or len 0.
void CopyOut(const std::string& s, char* buf, size_t len) {
  if (buf == nullptr || len == 0) return;
  const size_t n = std::min(s.size(), len - 1);
  std::memcpy(buf, s.data(), n);
  buf[n] = '\0';
}

int CodeOf(const Status& st) {
  switch (st.code()) {
    case StatusCode::kOk:
      return PT_OK;
    case StatusCode::kInvalidArgument:
      return PT_ERR_ARGUMENT;
    case StatusCode::kFailedPrecondition:
    case StatusCode::kOutOfRange:
      return PT_ERR_STATE;
    case StatusCode::kCapacityExceeded:
      return PT_ERR_CAPACITY;
    default:
      return PT_ERR_INTERNAL;
  }
}

// Records the outcome of one call on h: its code, and its message when it failed.
int Finish(pt_handle* h, const Status& st, int code) {
  h->error = st.ok() ? std::string() : st.message();
  return code;
}

// Runs f (returning an int code) and turns an escaping exception into PT_ERR_INTERNAL.
template <typename F>
int Guard(pt_handle* h, F&& f) {
  try {
    return f();
  } catch (const std::bad_alloc&) {
    if (h) h->error = "out of memory";
  } catch (const std::exception& e) {
    if (h) h->error = std::string("internal error: ") + e.what();
  } catch (...) {
    if (h) h->error = "internal error";
  }
  return PT_ERR_INTERNAL;
}

void ToC(const packtree::deploy::Placement& p, pt_placement* out) {
  out->x = p.box.x;
  out->y = p.box.y;
  out->z = p.box.z;
  out->l = p.box.l;
  out->w = p.box.w;
  out->h = p.box.h;
  out->orientation = p.orientation;
  out->from_proposal = p.from_proposal ? 1 : 0;
}

}  // namespace

extern "C" {

int pt_open(const char* bundle_path, pt_handle** out, char* err, size_t err_len) {
  CopyOut("", err, err_len);
  if (out == nullptr || bundle_path == nullptr) {
    CopyOut("pt_open: bundle_path and out must not be NULL", err, err_len);
    return PT_ERR_ARGUMENT;
  }
  *out = nullptr;
  pt_handle scratch;  // collects a message thrown before a handle exists
  const int code = Guard(&scratch, [&] {
    auto rt = packtree::deploy::Runtime::Open(bundle_path);
    if (!rt.ok()) {
      scratch.error = rt.status().message();
      return PT_ERR_BUNDLE;
    }
    auto* h = new pt_handle;
    h->runtime = std::move(rt).value();
    *out = h;
    return PT_OK;
  });
  if (code != PT_OK) CopyOut(scratch.error, err, err_len);
  return code;
}

int pt_reset(pt_handle* h, uint64_t seed) {
  if (h == nullptr) return PT_ERR_ARGUMENT;
  return Guard(h, [&] {
    h->runtime->Reset(seed);
    return Finish(h, Status::Ok(), PT_OK);
  });
}

int pt_decide(pt_handle* h, int32_t l, int32_t w, int32_t height, double density,
              pt_placement* out) {
  if (h == nullptr) return PT_ERR_ARGUMENT;
  if (out == nullptr)
    return Finish(h, packtree::InvalidArgument("pt_decide: out must not be NULL"), PT_ERR_ARGUMENT);
  return Guard(h, [&] {
    packtree::Item item{{l, w, height}, static_cast<float>(density)};
    auto d = h->runtime->Decide(item);
    if (!d.ok()) return Finish(h, d.status(), CodeOf(d.status()));
    if (!d->has_value()) return Finish(h, Status::Ok(), PT_FULL);
    ToC(**d, out);
    return Finish(h, Status::Ok(), PT_OK);
  });
}

int pt_observe(pt_handle* h, const pt_placement* made) {
  if (h == nullptr) return PT_ERR_ARGUMENT;
  if (made == nullptr)
    return Finish(h, packtree::InvalidArgument("pt_observe: made must not be NULL"),
                  PT_ERR_ARGUMENT);
  return Guard(h, [&] {
    packtree::deploy::Placement p;
    p.box = {made->x, made->y, made->z, made->l, made->w, made->h};
    p.orientation = made->orientation;
    const Status st = h->runtime->Observe(p);
    // Observe's only argument errors are placements the feasibility test refuses.
    return Finish(h, st,
                  st.code() == StatusCode::kInvalidArgument ? PT_ERR_INFEASIBLE : CodeOf(st));
  });
}

int pt_info(const pt_handle* h, pt_bundle_info* out) {
  if (h == nullptr || out == nullptr) return PT_ERR_ARGUMENT;
  return Guard(nullptr, [&] {
    const packtree::deploy::BundleInfo& i = h->runtime->info();
    const packtree::Setting& s = h->runtime->setting();
    std::memset(out, 0, sizeof *out);
    CopyOut(i.setting_name, out->setting, sizeof out->setting);
    CopyOut(i.setting_definition, out->definition, sizeof out->definition);
    CopyOut(i.sha256, out->sha256, sizeof out->sha256);
    out->bin_l = s.bin.l;
    out->bin_w = s.bin.w;
    out->bin_h = s.bin.h;
    out->orientation_count = s.orientation_count;
    out->schema_version = i.schema_version;
    out->has_proposer = i.has_proposer ? 1 : 0;
    out->proposals = i.proposals ? 1 : 0;
    out->golden_episodes = i.golden_episodes;
    return PT_OK;
  });
}

const char* pt_last_error(const pt_handle* h) {
  return h == nullptr ? "pt_last_error: no handle (NULL)" : h->error.c_str();
}

const char* pt_code_name(int code) {
  switch (code) {
    case PT_OK:
      return "PT_OK";
    case PT_FULL:
      return "PT_FULL";
    case PT_ERR_ARGUMENT:
      return "PT_ERR_ARGUMENT";
    case PT_ERR_STATE:
      return "PT_ERR_STATE";
    case PT_ERR_INFEASIBLE:
      return "PT_ERR_INFEASIBLE";
    case PT_ERR_BUNDLE:
      return "PT_ERR_BUNDLE";
    case PT_ERR_CAPACITY:
      return "PT_ERR_CAPACITY";
    case PT_ERR_INTERNAL:
      return "PT_ERR_INTERNAL";
    default:
      return "PT_UNKNOWN_CODE";
  }
}

void pt_close(pt_handle* h) { delete h; }

}  // extern "C"
