// Cell-matrix scatter (fluidsurf/cell_matrices.h).
#include "fluidsurf/cell_matrices.h"

#include <array>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace fluidsurf {

void add_cell_matrices(CellKernel kernel, const Eigen::Ref<const RowMatrixX3d>& x,
                       const Eigen::Ref<const RowMatrixX3i>& cell_nodes,
                       const Eigen::Ref<const RowMatrixXd>& coefficients,
                       const Eigen::Ref<const VectorXd>& constants,
                       const Eigen::Ref<const RowMatrixXi>& positions,
                       Eigen::Ref<VectorXd> values) {
  if (kernel == nullptr) throw std::invalid_argument("kernel is a null pointer");
  const Eigen::Index n_cells = cell_nodes.rows();
  if (positions.rows() != n_cells || (coefficients.cols() > 0 && coefficients.rows() != n_cells)) {
    std::ostringstream os;
    os << "cell_nodes has " << n_cells << " rows but positions has " << positions.rows()
       << " and coefficients " << coefficients.rows();
    throw std::invalid_argument(os.str());
  }
  // Validate everything first: a bad index must not leave values half-assembled.
  if (n_cells > 0) {
    if (cell_nodes.minCoeff() < 0 || cell_nodes.maxCoeff() >= x.rows())
      throw std::invalid_argument("cell_nodes: a node index is outside [0, n_nodes)");
    if (positions.size() > 0 &&
        (positions.minCoeff() < 0 || positions.maxCoeff() >= values.size())) {
      std::ostringstream os;
      os << "positions: an entry is outside [0, " << values.size() << ")";
      throw std::invalid_argument(os.str());
    }
  }
  const Eigen::Index entries = positions.cols();
  std::vector<double> element(static_cast<std::size_t>(entries));
  std::array<double, 9> coordinate_dofs;
  const double* no_coefficients = nullptr;
  for (Eigen::Index c = 0; c < n_cells; ++c) {
    for (int k = 0; k < 3; ++k)
      for (int d = 0; d < 3; ++d) coordinate_dofs[3 * k + d] = x(cell_nodes(c, k), d);
    std::fill(element.begin(), element.end(), 0.0);
    kernel(element.data(), coefficients.cols() > 0 ? coefficients.row(c).data() : no_coefficients,
           constants.data(), coordinate_dofs.data(), nullptr, nullptr);
    const std::int32_t* target = positions.row(c).data();
    for (Eigen::Index k = 0; k < entries; ++k) values[target[k]] += element[k];
  }
}

}  // namespace fluidsurf
