// Internal helpers shared by the geometry core's .cpp files (not installed, not part of
// the public API in fluidsurf/geometry.h).
#pragma once

#include "fluidsurf/geometry.h"

#include <Eigen/Dense>

#include <cstdint>
#include <sstream>
#include <stdexcept>
#include <string>

namespace fluidsurf {
namespace detail {

using Vec3 = Eigen::Vector3d;

/// Argument errors of the core: thrown as std::invalid_argument (ValueError in Python).
[[noreturn]] inline void fail(const std::string& msg) { throw std::invalid_argument(msg); }

/// Throws unless an argument called `name`, of the documented `shape`, has `expected` rows.
inline void require_rows(Eigen::Index rows, Eigen::Index expected, const char* name,
                         const char* shape) {
  if (rows != expected) {
    std::ostringstream os;
    os << name << " must have shape " << shape << " with " << expected << " rows, got " << rows;
    fail(os.str());
  }
}

/// Throws if a cell index is outside [0, n_vertices).
inline void require_valid_cells(const Eigen::Ref<const RowMatrixX3i>& cells,
                                Eigen::Index n_vertices) {
  for (Eigen::Index c = 0; c < cells.rows(); ++c)
    for (int k = 0; k < 3; ++k) {
      const std::int32_t v = cells(c, k);
      if (v < 0 || v >= n_vertices) {
        std::ostringstream os;
        os << "cells[" << c << ", " << k << "] = " << v << " is outside [0, " << n_vertices << ")";
        fail(os.str());
      }
    }
}

}  // namespace detail
}  // namespace fluidsurf
