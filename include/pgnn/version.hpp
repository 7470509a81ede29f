#pragma once
// The one source of pgnn's version: CMakeLists.txt reads these three lines (project(VERSION), the
// installed pgnnConfigVersion.cmake), and PGNN_VERSION_STRING / kVersion are made from them.
#define PGNN_VERSION_MAJOR 0
#define PGNN_VERSION_MINOR 1
#define PGNN_VERSION_PATCH 0

#define PGNN_DETAIL_STRINGIFY_(x) #x
#define PGNN_DETAIL_STRINGIFY(x) PGNN_DETAIL_STRINGIFY_(x)
#define PGNN_VERSION_STRING                 \
  PGNN_DETAIL_STRINGIFY(PGNN_VERSION_MAJOR) \
  "." PGNN_DETAIL_STRINGIFY(PGNN_VERSION_MINOR) "." PGNN_DETAIL_STRINGIFY(PGNN_VERSION_PATCH)

namespace pgnn {
inline constexpr const char* kVersion = PGNN_VERSION_STRING;
}  // namespace pgnn
