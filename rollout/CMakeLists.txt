find_package(TBB REQUIRED)
packtree_add_library(rollout
  SOURCES
    env_batch.cc
    observation.cc
    batch_policy.cc
  DEPS packtree::core TBB::tbb)
