"""fluidsurf.solver.mesh: the surface as a mesh, and what is computed on it.

    surfaces         gmsh builders, the file reader, validation, the dolfinx manifold
                     mesh and its METIS partition (create_surface)
    vertex_geometry  the C++ geometry kernels on a distributed mesh (VertexGeometry)
    gradient_fit     least-squares gradients over each vertex's 1-ring
    surface_report   mesh statistics and errors against the exact shape
    mesh_motion      the ALE slide: the tangential motion of least Dirichlet energy

Imports scene/ (SurfaceSpec), formats/ (surfaces read from a run's files), linear/
(METIS, PETSc) and the base modules.
"""
