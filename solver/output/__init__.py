"""fluidsurf.solver.output: what a run writes, and reading it back.

    run_output    a run's folder: measures.csv, surface.pvd, state.npz, scene.toml,
                  provenance.json (RunOutput)
    run_loader    a run's folder read back (load_run)
    surface_file  a surface with vertex fields (`fluidsurf surface --out`)
    plots         the plots of a run and the overlay of several
    figures       the paper-figure demos' options, scenes and figures
    analysis      power spectra and planar slices for the figures

Imports mesh/, formats/, scene/ and the base modules; nothing of the time loop (a
Simulation reaches RunOutput as an argument).
"""
