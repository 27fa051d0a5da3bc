"""Writes a non-convex surface mesh with gmsh: two unit spheres fused into a peanut.

The spheres' centres sit at x = +-`--offset`, so their union has a waist (a saddle-shaped
neck) of radius sqrt(1 - offset^2); gmsh's boolean union gives one closed surface with a
sharp crease along the neck, which the bending force rounds off at once. The mesh is
written as a gmsh .msh file, the format `[surface] kind = "file"` reads through gmsh
(demos/fused_spheres.toml uses the one this script wrote with its defaults).

    .venv/bin/python demos/make_fused_spheres.py [--h 0.07] [--offset 0.7]
        [--out demos/fused_spheres.msh]

Takes about a second.
"""

import argparse
import pathlib

import gmsh

from fluidsurf.solver.mesh.surfaces import mesh_cad_surface


def write_fused_spheres(path: str, h: float = 0.07, offset: float = 0.7) -> None:
    """Mesh the union of the unit spheres around (+-offset, 0, 0) with edge length h."""
    if not 0 < offset < 1:
        raise ValueError(f"--offset {offset}: the spheres must overlap, 0 < offset < 1")
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("fused_spheres")
        occ = gmsh.model.occ
        left, right = occ.addSphere(-offset, 0, 0, 1.0), occ.addSphere(offset, 0, 0, 1.0)
        occ.fuse([(3, left)], [(3, right)])
        occ.synchronize()
        # The physical group on the surfaces alone, so that only triangles are written.
        surfaces = [tag for _, tag in gmsh.model.getEntities(2)]
        gmsh.model.addPhysicalGroup(2, surfaces)
        mesh_cad_surface(gmsh, h)  # fluidsurf's own gmsh sizing, as for its built-in shapes
        gmsh.option.setNumber("Mesh.Binary", 1)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, default=0.07, help="edge length (default 0.07)")
    parser.add_argument("--offset", type=float, default=0.7,
                        help="centres at x = +-offset (default 0.7)")
    parser.add_argument("--out", default=str(pathlib.Path(__file__).with_name("fused_spheres.msh")))
    args = parser.parse_args()
    write_fused_spheres(args.out, args.h, args.offset)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
