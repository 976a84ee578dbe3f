# File formats: the readers of outside data and their writers, with the data types they
# fill, and the built-in mannequin (no stage of the pipeline, no Vulkan): what the fuzz
# targets and the sanitized reader tests link (fuzz/).
add_library(kdsm_io STATIC
  sample/mannequin.cpp
  levelset/marching_tets.cpp
  body/body.cpp
  body/skeleton.cpp
  body/gltf_import.cpp
  body/gltf_export.cpp
  body/bvh_import.cpp
  io/atomic_file.cpp
  io/json_write.cpp
  io/npy.cpp
  io/ply.cpp
  io/mesh_io.cpp
  tetmesh/tet_mesh.cpp
  kdsm/kdsm_file.cpp
  net/network.cpp
  net/model_file.cpp
  dataset/manifest.cpp
  dataset/stage_table.cpp
  embed/table1.cpp)
target_include_directories(kdsm_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kdsm_io PUBLIC kdsm_kernels_cpu Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE TinyGLTF::TinyGLTF ZLIB::ZLIB)
target_compile_definitions(kdsm_io PRIVATE KDSM_VERSION="${PROJECT_VERSION}")

# Core: the stages (no Vulkan types). The kdsm executable: the CLI.
add_library(kdsm_core STATIC
  mesh/topology.cpp
  levelset/level_set.cpp
  tetmesh/red_green.cpp
  tetmesh/tet_locator.cpp
  body/closest_point.cpp
  skinning/tet_weights.cpp
  io/vtu.cpp
  kdsm/build.cpp
  kdsm/cloth_reach.cpp
  sample/tshirt.cpp
  sample/pose_limits.cpp
  cloth/pixel_map.cpp
  cloth/pixel_image.cpp
  cloth/drape.cpp
  sim/cloth_sim.cpp
  sim/sparse_ldlt.cpp
  sim/mesh_collider.cpp
  sim/self_collision.cpp
  sim/piercing.cpp
  sim/collision_body.cpp
  sim/delta_mush.cpp
  sim/ground_truth.cpp
  embed/embed.cpp
  embed/method2.cpp
  embed/hybrid.cpp
  embed/morph_laplacian.cpp
  embed/methods.cpp
  io/png.cpp
  io/mesh_render.cpp
  dataset/pose_sampler.cpp
  dataset/ground_truth_source.cpp
  dataset/generate_inputs.cpp
  dataset/chunk_store.cpp
  dataset/pose_rows.cpp
  dataset/generate.cpp
  io/bitmap_font.cpp
  cloth/cloth_import.cpp
  io/plot.cpp
  net/training_data.cpp
  net/infer.cpp
  eval/volume.cpp
  eval/evaluate.cpp)
target_include_directories(kdsm_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
if(KDSM_WITH_TETGEN)
  # TetGen is AGPL-3: a binary linked with it is AGPL (README). No CMake config upstream.
  find_library(TETGEN_LIBRARY tet REQUIRED)
  find_path(TETGEN_INCLUDE tetgen.h REQUIRED)
  target_sources(kdsm_core PRIVATE tetmesh/tetgen_mesher.cpp)
  target_include_directories(kdsm_core PRIVATE ${TETGEN_INCLUDE})
  target_link_libraries(kdsm_core PRIVATE ${TETGEN_LIBRARY})
  target_compile_definitions(kdsm_core PUBLIC KDSM_HAVE_TETGEN)
endif()
target_include_directories(kdsm_core PRIVATE ${CHOLMOD_INCLUDE_DIR})
target_link_libraries(kdsm_core PRIVATE ${CHOLMOD_LIBRARY})
target_link_libraries(kdsm_core PUBLIC kdsm_io kdsm_kernels Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE TinyGLTF::TinyGLTF OpenVDB::openvdb ZLIB::ZLIB PNG::PNG OpenMeshCore OpenMeshTools)
target_compile_definitions(kdsm_core PRIVATE KDSM_VERSION="${PROJECT_VERSION}")
# The two files that include OpenMesh's headers compile without assert(), as Debian's
# OpenMesh library itself is built: its property accessors assert a type-name string
# comparison on every access, and in the test builds (assertions on) that made the
# decimation of the collision body ~4× slower. The files have no asserts of their own.
set_source_files_properties(sim/collision_body.cpp mesh/topology.cpp PROPERTIES COMPILE_DEFINITIONS NDEBUG)
# Method 2's frames round every operation as compute_shaders/uvn_frames.comp does (kernels/uvn.h).
set_source_files_properties(embed/method2.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)

add_executable(kdsm
  cli/main.cpp
  cli/entry.cpp
  cli/args.cpp
  cli/devices_command.cpp
  cli/body_command.cpp
  cli/build_command.cpp
  cli/shirt_command.cpp
  cli/sample_command.cpp
  cli/sim_pictures.cpp
  cli/simulate_command.cpp
  cli/ground_truth_source.cpp
  cli/methods_command.cpp
  cli/progress.cpp
  cli/lbs_command.cpp
  cli/import_command.cpp
  cli/generate_command.cpp
  cli/train_command.cpp
  cli/infer_command.cpp
  cli/eval_command.cpp)
target_link_libraries(kdsm PRIVATE kdsm_core)
if(KDSM_WITH_TORCH)
  # Training and libtorch's forward pass: the only code that includes torch/torch.h. It
  # links into kdsm-train alone, which `kdsm train` execs (cli/train_command.cpp), so no
  # other command loads libtorch.
  add_library(kdsm_torch STATIC net/train.cpp)
  target_link_libraries(kdsm_torch PUBLIC kdsm_core ${TORCH_LIBRARIES})
  target_compile_definitions(kdsm_torch PUBLIC KDSM_HAVE_TORCH)
  add_executable(kdsm-train cli/train_main.cpp cli/entry.cpp cli/args.cpp cli/progress.cpp cli/train_command.cpp)
  target_link_libraries(kdsm-train PRIVATE kdsm_torch)
  target_compile_definitions(kdsm-train PRIVATE KDSM_VERSION="${PROJECT_VERSION}")
  add_dependencies(kdsm kdsm-train)  # building kdsm builds its trainer
endif()
target_compile_definitions(kdsm PRIVATE KDSM_VERSION="${PROJECT_VERSION}")
