# Given to each build as CMAKE_PROJECT_INCLUDE.  The message wheels' exported
# <package>__rosidl_generator_py targets name the include directories of the machine that
# built the wheels (/opt/python/...), which fail the generate step here: at the end of the
# configure, point them at this interpreter's Python and NumPy headers.
function(smc_control_use_this_python)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
  get_property(targets DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(target IN LISTS targets)
    if(target MATCHES "__rosidl_generator_py$")
      set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES
        "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
    endif()
  endforeach()
endfunction()
cmake_language(DEFER CALL smc_control_use_this_python)
