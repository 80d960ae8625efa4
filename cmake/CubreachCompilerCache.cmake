# Compiles through ccache when it is installed (scripts/install-deps.sh installs it), so that a
# fresh clone of the same commit, such as CI's right after the work, reuses what the working tree
# compiled. base_dir makes the absolute paths under the source tree relative before hashing, and
# hash_dir off keeps the clone's folder out of the hash of builds with debug information (their
# DW_AT_comp_dir then names the tree that first compiled them). -DCUBREACH_CCACHE=OFF, or no
# ccache on the machine, builds without it.
option(CUBREACH_CCACHE "Compile through ccache when it is found" ON)
if(CUBREACH_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  find_program(CUBREACH_CCACHE_PROGRAM ccache)
  if(CUBREACH_CCACHE_PROGRAM)
    set(launcher env CCACHE_BASEDIR=${PROJECT_SOURCE_DIR} CCACHE_NOHASHDIR=1
        ${CUBREACH_CCACHE_PROGRAM})
    set(CMAKE_C_COMPILER_LAUNCHER ${launcher})
    set(CMAKE_CXX_COMPILER_LAUNCHER ${launcher})
    message(STATUS "Compiler cache: ${CUBREACH_CCACHE_PROGRAM} (base_dir ${PROJECT_SOURCE_DIR})")
  endif()
endif()
