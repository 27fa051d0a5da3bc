"""fluidsurf.solver: meshes, spaces, PETSc, the time loop, I/O and the command line."""
