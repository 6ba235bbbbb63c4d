// deploy_make_bundle CHECKPOINT SETTING OUT_BUNDLE OUT_EXPECTED EPISODES: the C API test's
// fixture. Writes the bundle of CHECKPOINT for SETTING and, for sequences 0..EPISODES-1 of
// `packtree eval --seed 7` on it, eval's own decisions (core's RunEpisode with the checkpoint's
// NetworkPolicy) as text lines "episode seed l w h density placed x y z pl pw ph" (placed 0: the
// container was full for that item, the episode ends there).
#include <cstdio>
#include <cstdlib>
#include <string>

#include "core/environment.h"
#include "core/evaluate.h"
#include "core/random.h"
#include "deploy/runtime/bundle.h"
#include "model/network_policy.h"

namespace {

int Fail(const packtree::Status& st) {
  std::fprintf(stderr, "deploy_make_bundle: %s\n", st.message().c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace packtree;
  if (argc != 6) {
    std::fprintf(stderr,
                 "usage: deploy_make_bundle CHECKPOINT SETTING OUT_BUNDLE OUT_EXPECTED "
                 "EPISODES\n");
    return 2;
  }
  const std::string checkpoint = argv[1];
  StatusOr<Setting> setting = NamedSetting(argv[2]);
  if (!setting.ok()) return Fail(setting.status());
  StatusOr<deploy::Bundle> bundle = deploy::BundleFromCheckpoint(checkpoint, *setting, 2, 1);
  if (!bundle.ok()) return Fail(bundle.status());
  Status st = deploy::WriteBundle(argv[3], *bundle);
  if (!st.ok()) return Fail(st);

  StatusOr<std::unique_ptr<Policy>> policy = model::LoadNetworkPolicy(checkpoint, *setting);
  if (!policy.ok()) return Fail(policy.status());
  std::FILE* out = std::fopen(argv[4], "w");
  if (!out) return Fail(IoError(std::string("cannot write ") + argv[4]));
  Environment env(*setting);
  const uint64_t seed = 7;
  const int episodes = std::atoi(argv[5]);
  for (int k = 0; k < episodes; ++k) {
    StatusOr<ItemSequence> items = GenerateSequence(*setting, seed, k);
    if (!items.ok()) return Fail(items.status());
    const uint64_t episode_seed = TestEpisodeSeed(seed, k);
    StatusOr<EpisodeResult> r = RunEpisode(env, **policy, *items, episode_seed, true);
    if (!r.ok()) return Fail(r.status());
    for (size_t i = 0; i < items->size() && i <= r->placements.size(); ++i) {
      const Item& it = (*items)[i];
      const bool placed = i < r->placements.size();
      const Box3 b = placed ? r->placements[i] : Box3{};
      std::fprintf(out, "%d %llu %d %d %d %.9g %d %d %d %d %d %d %d\n", k,
                   static_cast<unsigned long long>(episode_seed), it.size.l, it.size.w, it.size.h,
                   it.density, placed ? 1 : 0, b.x, b.y, b.z, b.l, b.w, b.h);
    }
  }
  if (std::fclose(out) != 0) return Fail(IoError(std::string("cannot write ") + argv[4]));
  return 0;
}
