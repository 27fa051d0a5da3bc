"""fluidsurf.solver.formats: the files fluidsurf writes and reads back itself.

    vtk    VTK XML surfaces: a frame's .vtu pieces and .pvtu, the .pvd series; read back
           with xml.etree and numpy (also other writers' pieces, dolfinx's older output)
    state  state.npz, the last good state of a run: written, read and checked

numpy and the base modules only: mesh/ reads a surface from a run's files through them,
stepping/ restarts from a state and output/ writes and loads a run with them.
"""
