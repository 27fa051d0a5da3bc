// Cell-matrix scatter (fluidsurf/cell_matrices.h).
#include "fluidsurf/cell_matrices.h"

#include <algorithm>
#include <array>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace fluidsurf {

void add_cell_matrices(const std::vector<CellBlock>& blocks,
                       const Eigen::Ref<const RowMatrixX3d>& x,
                       const Eigen::Ref<const RowMatrixX3i>& cell_nodes,
                       const Eigen::Ref<const RowMatrixX3i>& cell_dofs,
                       Eigen::Ref<VectorXd> values) {
  const Eigen::Index n_cells = cell_nodes.rows();
  // Validate everything first: a bad index must not leave values half-assembled.
  if (n_cells > 0 && (cell_nodes.minCoeff() < 0 || cell_nodes.maxCoeff() >= x.rows()))
    throw std::invalid_argument("cell_nodes: a node index is outside [0, n_nodes)");
  if (cell_dofs.rows() != n_cells) {
    std::ostringstream os;
    os << "cell_dofs has " << cell_dofs.rows() << " rows but cell_nodes " << n_cells;
    throw std::invalid_argument(os.str());
  }
  if (n_cells > 0 && cell_dofs.minCoeff() < 0)
    throw std::invalid_argument("cell_dofs: a dof is negative");
  const Eigen::Index dofs = n_cells > 0 ? Eigen::Index{cell_dofs.maxCoeff()} + 1 : 0;
  Eigen::Index largest = 0, widest = 0;
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const CellBlock& block = blocks[b];
    std::ostringstream os;
    os << "block " << b << ": ";
    if (block.kernel == nullptr) throw std::invalid_argument(os.str() + "the kernel is null");
    if (block.positions.rows() != n_cells) {
      os << "cell_nodes has " << n_cells << " rows but positions has " << block.positions.rows();
      throw std::invalid_argument(os.str());
    }
    if (block.positions.size() > 0 &&
        (block.positions.minCoeff() < 0 || block.positions.maxCoeff() >= values.size())) {
      os << "positions: an entry is outside [0, " << values.size() << ")";
      throw std::invalid_argument(os.str());
    }
    Eigen::Index width = 0;
    for (std::size_t w = 0; w < block.coefficients.size(); ++w) {
      const NodalCoefficient& coefficient = block.coefficients[w];
      if (coefficient.block_size <= 0 ||
          coefficient.values.size() < coefficient.block_size * dofs) {
        os << "coefficient " << w << ": block size " << coefficient.block_size << " and "
           << coefficient.values.size() << " values do not cover the " << dofs << " dofs";
        throw std::invalid_argument(os.str());
      }
      width += 3 * coefficient.block_size;
    }
    largest = std::max(largest, block.positions.cols());
    widest = std::max(widest, width);
  }
  std::vector<double> element(static_cast<std::size_t>(largest));
  std::vector<double> w(static_cast<std::size_t>(widest));
  std::array<double, 9> coordinate_dofs;
  for (Eigen::Index c = 0; c < n_cells; ++c) {
    for (int k = 0; k < 3; ++k)
      for (int d = 0; d < 3; ++d) coordinate_dofs[3 * k + d] = x(cell_nodes(c, k), d);
    for (const CellBlock& block : blocks) {
      double* next = w.data();
      for (const NodalCoefficient& coefficient : block.coefficients) {
        const int bs = coefficient.block_size;
        for (int k = 0; k < 3; ++k) {
          const double* source = coefficient.values.data() + Eigen::Index{bs} * cell_dofs(c, k);
          next = std::copy(source, source + bs, next);
        }
      }
      const Eigen::Index entries = block.positions.cols();
      std::fill(element.begin(), element.begin() + entries, 0.0);
      block.kernel(element.data(), w.data(), block.constants.data(), coordinate_dofs.data(),
                   nullptr, nullptr);
      const std::int32_t* target = block.positions.row(c).data();
      for (Eigen::Index k = 0; k < entries; ++k) values[target[k]] += element[k];
    }
  }
}

}  // namespace fluidsurf
