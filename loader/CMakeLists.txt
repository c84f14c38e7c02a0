# The loader is one header: an INTERFACE target, usable by add_subdirectory or after installation.
add_library(ivm_loader INTERFACE)
add_library(ivm::loader ALIAS ivm_loader)
target_include_directories(ivm_loader INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set_target_properties(ivm_loader PROPERTIES EXPORT_NAME loader)
