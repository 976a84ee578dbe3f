# kdsm_embed_shaders(TARGET target SHADERS a.comp b.comp ...)
#
# Compiles each GLSL compute shader to SPIR-V with glslangValidator at build time and
# writes it as a C array into a generated header `<name>_spv.h` (array `k<Name>Spv`,
# e.g. lbs.comp -> lbs_spv.h, kLbsSpv). A shader that fails to compile fails the build.
# The generated headers are put on TARGET's include path.
#
# A variant of a shader is named `a.comp@variant_name@MACRO`: a.comp compiled with -DMACRO
# into variant_name_spv.h (e.g. a pipeline that needs a device feature the plain one does
# not, such as doubles).
function(kdsm_embed_shaders)
  cmake_parse_arguments(ARG "" "TARGET" "SHADERS" ${ARGN})
  set(out_dir ${CMAKE_CURRENT_BINARY_DIR}/shaders)
  file(MAKE_DIRECTORY ${out_dir})
  set(headers)
  foreach(entry ${ARG_SHADERS})
    string(REPLACE "@" ";" fields ${entry})
    list(GET fields 0 src)
    get_filename_component(name ${src} NAME_WE)
    get_filename_component(abs ${src} ABSOLUTE)
    set(defines)
    list(LENGTH fields n_fields)
    if(n_fields EQUAL 3)
      list(GET fields 1 name)
      list(GET fields 2 macro)
      set(defines -D${macro})
    endif()
    # kLbsSpv from lbs, kPointInTetSpv from point_in_tet.
    string(REPLACE "_" ";" parts ${name})
    set(var "k")
    foreach(p ${parts})
      string(SUBSTRING ${p} 0 1 first)
      string(TOUPPER ${first} first)
      string(SUBSTRING ${p} 1 -1 rest)
      string(APPEND var "${first}${rest}")
    endforeach()
    string(APPEND var "Spv")
    set(header ${out_dir}/${name}_spv.h)
    add_custom_command(
      OUTPUT ${header}
      COMMAND ${GLSLANG_VALIDATOR} -V --target-env vulkan1.1 -Os ${defines}
              --vn ${var} -o ${header} ${abs}
      DEPENDS ${abs}
      COMMENT "glslangValidator ${name}.comp -> ${name}_spv.h"
      VERBATIM)
    list(APPEND headers ${header})
  endforeach()
  add_custom_target(${ARG_TARGET}_shaders DEPENDS ${headers})
  add_dependencies(${ARG_TARGET} ${ARG_TARGET}_shaders)
  target_include_directories(${ARG_TARGET} PRIVATE ${out_dir})
endfunction()
