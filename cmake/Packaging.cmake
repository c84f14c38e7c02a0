# Installation: the ivm command, the loader header, a CMake package (find_package(ivm CONFIG) gives
# ivm::loader) and a pkg-config file (ivm.pc). The loader also works by add_subdirectory(loader) or
# by copying loader/ivm.h.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

install(FILES ${PROJECT_SOURCE_DIR}/loader/ivm.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS ivm_loader EXPORT ivmTargets)
if(TARGET ivm)
  # Exported too, as ivm::ivm, so that ivm_convert_meshes() works from an installed package.
  install(TARGETS ivm EXPORT ivmTargets RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

set(IVM_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/ivm)
install(EXPORT ivmTargets NAMESPACE ivm:: DESTINATION ${IVM_CMAKE_DIR})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/ivmConfig.cmake.in
  ${PROJECT_BINARY_DIR}/ivmConfig.cmake INSTALL_DESTINATION ${IVM_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/ivmConfigVersion.cmake COMPATIBILITY SameMajorVersion
  ARCH_INDEPENDENT)
install(FILES ${PROJECT_BINARY_DIR}/ivmConfig.cmake ${PROJECT_BINARY_DIR}/ivmConfigVersion.cmake
  ${PROJECT_SOURCE_DIR}/cmake/IvmConvert.cmake DESTINATION ${IVM_CMAKE_DIR})

configure_file(${PROJECT_SOURCE_DIR}/cmake/ivm.pc.in ${PROJECT_BINARY_DIR}/ivm.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/ivm.pc DESTINATION ${CMAKE_INSTALL_DATADIR}/pkgconfig)
