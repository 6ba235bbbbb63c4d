find_package(nlohmann_json 3 REQUIRED)
add_library(packtree_train_test_fixture STATIC replay_fixture.cc)
target_link_libraries(packtree_train_test_fixture PUBLIC packtree_model_test_fixture packtree::train
  nlohmann_json::nlohmann_json PRIVATE packtree_hdf5)

foreach(name replay_io_test replay_crash_test replay_cli_test)
  packtree_add_test(train_${name} SOURCES ${name}.cc
    DEPS packtree_train_test_fixture packtree::train packtree_hdf5 LABELS train)
endforeach()

# The trainer (determinism, resume, checkpoint as a policy, config).
packtree_add_test(train_trainer_test SOURCES trainer_test.cc
  DEPS packtree_train_test_fixture packtree::train LABELS train)

# The encoder option (sw-gan / gat / reference): config, network layout, training, checkpoint.
packtree_add_test(train_encoder_option_test SOURCES encoder_option_test.cc DEPS packtree::train
  LABELS train)

# What a checkpoint was trained on: setting_definition, renamed presets, eval notes.
packtree_add_test(train_setting_definition_test SOURCES setting_definition_test.cc
  DEPS packtree::train LABELS train)

# Every committed models/*.h5 loads and evaluates exactly as it did before the schema changed.
packtree_add_test(train_model_migration_test SOURCES model_migration_test.cc DEPS packtree::train
  LABELS train)

# The diffusion proposer in the trainer: gate, determinism, resume, checkpoint, replay.
packtree_add_test(train_diffusion_trainer_test SOURCES diffusion_trainer_test.cc
  DEPS packtree::train LABELS train)

# The Communicator's fixed-order sum over in-process ranks against the serial tree (no MPI needed).
packtree_add_test(train_mpi_communicator_test SOURCES mpi_communicator_test.cc DEPS packtree::train
  LABELS train)

# Data-parallel training under mpirun, 1 and 2 ranks (docs/cluster.md): needs the MPI build.
if(MPI_C_FOUND AND TARGET packtree)
  packtree_add_test(train_mpi_train_test SOURCES mpi_train_test.cc DEPS packtree::train
    nlohmann_json::nlohmann_json
    LABELS mpi)
  target_compile_definitions(train_mpi_train_test PRIVATE
    PACKTREE_MPIEXEC="${MPIEXEC_EXECUTABLE}")
  add_dependencies(train_mpi_train_test packtree)
  set_tests_properties(train_mpi_train_test PROPERTIES TIMEOUT 300)
endif()
