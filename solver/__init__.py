"""fluidsurf.solver: scenes, meshes, PETSc, the time loop, output and the command line.

Sub-packages and base modules, lowest first. A module imports only from its own layer
and the layers below it (tests/test_layout.py checks every import, deferred ones
included; docs/layout.md):

    errors, logs, exact   the base: exceptions, logging set-up, closed forms of the
                          built-in shapes (numpy and the standard library only)
    scene/                what a run is asked to do: scene files read and validated,
                          [surface] (SurfaceSpec), formulas, the docs/scenes.md generator;
                          no gmsh, dolfinx, MPI or PETSc
    formats/              the files fluidsurf reads and writes itself: VTK XML (vtk),
                          state.npz (state)
    linear/               PETSc linear algebra: the monolithic solve, fieldsplit's sweep,
                          the block LU, METIS, PETSc's C API through cffi; no dolfinx
    assembly/             the fast FE assembly into the vertex-interleaved matrix
    mesh/                 surfaces (gmsh, files, validation, the dolfinx mesh), the vertex
                          geometry, gradient fits, the surface report, the ALE slide
    output/               a run's folder written and read back, surface files, plots,
                          the paper figures
    stepping/             the time stepper (Simulation), the step-size controller, the
                          surface checks after each step, run_scene
    cli                   the `fluidsurf` command; nothing imports it

Below all of them, outside this package: fluidsurf.geometry and fluidsurf.assembly (the
C++ kernels) and fluidsurf.forms (the UFL forms).
"""
