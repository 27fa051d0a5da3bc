"""fluidsurf.solver.linear: the linear algebra, PETSc and METIS, without dolfinx.

    linear_solver  MonolithicSolver (direct, lagged-lu, fieldsplit, petsc) and the
                   vertex-interleaved numbering of the block system
    block_sweep    fieldsplit's preconditioner: the symmetric block Gauss-Seidel sweep
    block_lu       the scalar block's LU of vertex blocks (a PETSc python PC)
    metis          METIS through cffi: nested dissection and the ranks' partition
    petsc_capi     the PETSc C functions petsc4py 3.18 does not wrap (COO assembly, ...)

Imports only the base modules.
"""
