# The packing world: standard library only (no Eigen, TBB, HDF5 or OpenCV).
packtree_add_library(core
  SOURCES
    candidates.cc
    environment.cc
    evaluate.cc
    heuristics.cc
    heuristics_grid.cc
    formats.cc
    item_source.cc
    packing_state.cc
    policy.cc
    proposal.cc
    random.cc
    setting.cc
    stability.cc
    workspace.cc)
