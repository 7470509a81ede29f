#pragma once
#define PGNN_VERSION_MAJOR 0
#define PGNN_VERSION_MINOR 1
#define PGNN_VERSION_PATCH 0
#define PGNN_VERSION_STRING "0.1.0"

namespace pgnn {
inline constexpr const char* kVersion = PGNN_VERSION_STRING;
}  // namespace pgnn
