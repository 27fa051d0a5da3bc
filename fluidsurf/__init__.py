"""fluidsurf: fluid deformable surfaces (surface Navier-Stokes with Helfrich bending).

The Python route (README, "Python API"); each name is imported when first used, so
that `import fluidsurf` stays cheap (no MPI, dolfinx or matplotlib until needed):

    load_scene(path, overrides=())        read and validate a scene file (TOML)
    scene_from_dict(data, source, overrides)  the same from nested dicts
    run_scene(scene, out_dir, ...)        run a scene to t_end, writing a run folder
    Simulation(scene, comm)               the time stepper: .step(), .measures(), .t
    load_run(directory)                   read a run folder back: measures, scene,
                                          provenance, frames
    plot_runs(directories, out, columns)  the figures `fluidsurf plot` makes
    Scene, Run                            the classes of a scene and of a loaded run
    InputError, SimulationFailure         bad input (nothing run); a failed run

`fluidsurf.geometry` holds the C++ geometry kernels (mesh motion, normal update,
curvature recovery, mesh measures and surface validation) on plain numpy arrays;
`fluidsurf.assembly` the C++ cell loop of the fast FE assembly.
"""

__version__ = "0.1.0"

#: public name -> (module, attribute), imported on first use.
_EXPORTS = {
    "load_scene": ("fluidsurf.solver.scene.scene", "load_scene"),
    "scene_from_dict": ("fluidsurf.solver.scene.scene", "scene_from_dict"),
    "Scene": ("fluidsurf.solver.scene.scene", "Scene"),
    "run_scene": ("fluidsurf.solver.stepping.run", "run_scene"),
    "Simulation": ("fluidsurf.solver.stepping.simulation", "Simulation"),
    "SimulationFailure": ("fluidsurf.solver.errors", "SimulationFailure"),
    "load_run": ("fluidsurf.solver.output.run_loader", "load_run"),
    "Run": ("fluidsurf.solver.output.run_loader", "Run"),
    "plot_runs": ("fluidsurf.solver.output.plots", "plot_runs"),
    "InputError": ("fluidsurf.solver.errors", "InputError"),
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name):
    if name in _EXPORTS:
        import importlib

        module, attribute = _EXPORTS[name]
        value = getattr(importlib.import_module(module), attribute)
        globals()[name] = value  # the next look-up does not come here
        return value
    raise AttributeError(f"module 'fluidsurf' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
