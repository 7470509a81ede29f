# Example programs and the pgnn command-line tool. Every examples/*.cpp is a program;
# pgnn_cli.cpp builds the `pgnn` tool, which is installed with the package.
file(GLOB PGNN_EXAMPLE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src IN LISTS PGNN_EXAMPLE_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE pgnn::pgnn pgnn_warnings)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
endforeach()
if(TARGET pgnn_cli)
  set_target_properties(pgnn_cli PROPERTIES OUTPUT_NAME pgnn)
  install(TARGETS pgnn_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

# A worked custom base model (examples/custom_model/): built and run as an example program.
add_executable(custom_model custom_model/custom_model.cpp)
target_link_libraries(custom_model PRIVATE pgnn::pgnn pgnn_warnings)
