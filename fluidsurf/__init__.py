"""fluidsurf: fluid deformable surfaces (surface Navier-Stokes with Helfrich bending).

`fluidsurf.geometry` holds the C++ geometry kernels (mesh motion, normal update,
curvature recovery, mesh measures and surface validation) on plain numpy arrays.
"""

__version__ = "0.1.0"
