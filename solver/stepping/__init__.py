"""fluidsurf.solver.stepping: the time loop.

    simulation  Simulation: the spaces, forms and monolithic system of one step
    time_step   the adaptive step-size controller
    checks      the surface checks after every step (SurfaceChecker)
    run         run_scene: a scene to t_end, with checks, output and restarts

Imports every layer below it: assembly/, linear/, mesh/, output/, formats/, scene/ and
fluidsurf.forms.
"""
