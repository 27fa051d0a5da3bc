"""fluidsurf.solver.assembly: the fast FE assembly.

    cell_assembly  the cell matrices of every block form added straight into the
                   vertex-interleaved matrix by the C++ cell loop (fluidsurf.assembly);
                   FastAssemblyUnsupported where dolfinx's block assembly serves instead

Imports linear/ (the interleaved layout, fieldsplit's blocks, PETSc's COO assembly) and
the base modules.
"""
