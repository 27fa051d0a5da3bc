"""fluidsurf.forms: the UFL forms of the scheme, one module per equation."""
