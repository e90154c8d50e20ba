# wbc._kernel: the compiled control step (src/), built by scikit-build-core on `pip install`.
# Pinocchio, Boost and Eigen are used as header-only C++ libraries; their headers come
# from the wheels listed in pyproject.toml's [build-system] requires (cmeel prefixes).
cmake_minimum_required(VERSION 3.18...3.31)
project(wbc_kernel LANGUAGES CXX)

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)

execute_process(COMMAND "${Python_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/headers.py"
                OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE WBC_HEADER_DIRS
                RESULT_VARIABLE WBC_HEADERS_FOUND)
if(NOT WBC_HEADERS_FOUND EQUAL 0)
  message(FATAL_ERROR "wbc kernel: the C++ headers of Eigen, Pinocchio, coal or Boost were not found")
endif()
message(STATUS "wbc kernel headers: ${WBC_HEADER_DIRS}")
execute_process(COMMAND "${Python_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/headers.py" --library
                OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE WBC_PINOCCHIO_LIBRARY
                RESULT_VARIABLE WBC_LIBRARY_FOUND)
if(NOT WBC_LIBRARY_FOUND EQUAL 0)
  message(FATAL_ERROR "wbc kernel: libpinocchio_default.so was not found (the libpinocchio wheel)")
endif()
get_filename_component(WBC_PINOCCHIO_LIBDIR "${WBC_PINOCCHIO_LIBRARY}" DIRECTORY)
execute_process(COMMAND "${Python_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/headers.py" --library libcoal.so
                OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE WBC_COAL_LIBRARY
                RESULT_VARIABLE WBC_COAL_FOUND)
if(NOT WBC_COAL_FOUND EQUAL 0)
  message(FATAL_ERROR "wbc kernel: libcoal.so was not found (the libcoal wheel, a dependency of libpinocchio)")
endif()

# one unit per piece (kinematics, each solver's algebra, each task type), compiled in parallel;
# only kinematics.cpp and robot_model.cpp include Pinocchio. A task type's file in src/tasks/ is found here by name.
file(GLOB WBC_TASK_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/tasks/*.cpp")
nanobind_add_module(_kernel NOMINSIZE NOSTRIP   # symbols for profilers (install strips)
                    src/module.cpp src/controller.cpp src/solvers.cpp src/active_set.cpp src/linalg.cpp
                    src/snapshot.cpp src/kinematics.cpp src/pixels.cpp src/world.cpp src/world_bind.cpp src/robot_model.cpp src/collision.cpp src/task.cpp ${WBC_TASK_SOURCES})

# at most two of the kernel's units compile at once, whatever the build's parallelism (Ninja's
# default is the cores + 2): the heaviest take 1.1-1.2 GB each (wbc/kernel/README.md)
set_property(GLOBAL APPEND PROPERTY JOB_POOLS wbc_kernel_compile=2)
set_target_properties(_kernel PROPERTIES JOB_POOL_COMPILE wbc_kernel_compile)
target_compile_features(_kernel PRIVATE cxx_std_17)
target_include_directories(_kernel SYSTEM PRIVATE ${WBC_HEADER_DIRS})
# what Pinocchio's CMake package asks of its users (its joint variant has more than 20 types)
target_compile_definitions(_kernel PRIVATE BOOST_MPL_LIMIT_LIST_SIZE=30 BOOST_MPL_LIMIT_VECTOR_SIZE=30
                           BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS BOOST_FUSION_INVOKE_MAX_ARITY=12
                           # products of matrices this small are faster coefficient by coefficient
                           # than through Eigen's blocked GEMM (measured: 25 % of a step)
                           EIGEN_GEMM_TO_COEFFBASED_THRESHOLD=64)
# Pinocchio's algorithms for double come compiled in libpinocchio_default.so (same wheel as the
# headers): declared extern, they are linked, not instantiated here (measured: the kernel's
# compile 114 -> 79 s, its peak memory 4.0 -> 3.1 GB). Found at run time next to the package:
# <site-packages>/wbc/_kernel*.so -> <site-packages>/cmeel.prefix/lib.
target_compile_definitions(_kernel PRIVATE PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION)
# and coal's distances (collision.cpp), from its wheel (found at run time in the same folder)
target_link_libraries(_kernel PRIVATE "${WBC_PINOCCHIO_LIBRARY}" "${WBC_COAL_LIBRARY}")
set_target_properties(_kernel PROPERTIES BUILD_RPATH "${WBC_PINOCCHIO_LIBDIR}"
                      INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib")
install(TARGETS _kernel LIBRARY DESTINATION wbc)
