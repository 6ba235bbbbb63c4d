find_package(TBB REQUIRED)
packtree_add_library(rollout
  SOURCES
    env_batch.cc
    batch_policy.cc
    evaluation.cc
  DEPS packtree::model packtree::core TBB::tbb)
