"""fluidsurf.solver.scene: what a run is asked to do, read and checked before any mesh.

    scene         the sections' dataclasses, the presets, the ranges, load_scene,
                  scene_from_dict (solver/scene/scene.py)
    surface_spec  [surface]: SurfaceSpec, the kinds and normal sources
    formula       the safe expression parser of [initial] formula (never eval'd)
    scene_doc     docs/scenes.md, generated from the above

Imports only the base modules (errors, exact): reading a scene loads neither gmsh, dolfinx,
MPI nor PETSc (tests/test_layout.py).
"""
