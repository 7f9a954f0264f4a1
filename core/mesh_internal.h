/* mesh_internal.h — helpers shared by mesh.c (checks, repair), mesh_import.c and mesh_builtin.c (the
 * generated meshes). Not a public contract: only core/mesh*.c and the mesh unit test
 * include it.
 */
#ifndef PS_MESH_INTERNAL_H
#define PS_MESH_INTERNAL_H

#include <stdbool.h>
#include <stdint.h>

#include "mesh.h"

#define MESH_DEFAULT_MAX_VERTICES 4000000u
#define MESH_DEFAULT_MAX_TRIANGLES 4000000u

/* Allocates a zeroed mesh with room for nvertices and ntriangles (uvs and tangents only
 * when asked). Returns NULL when memory runs out, with nothing left allocated. */
mesh *mesh_alloc(uint32_t nvertices, uint32_t ntriangles, bool with_uvs, bool with_tangents);

/* Repairs what importers leave broken rather than rejecting the mesh: normals that are
 * zero or not finite are rebuilt from the area-weighted normals of the faces around the
 * vertex (any unit vector when those are degenerate too), every other normal is
 * renormalised; non-finite UVs become 0; tangents are made unit and orthogonal to the
 * normal (any perpendicular when that is impossible) with w = +-1. Positions are left
 * alone: non-finite positions are for mesh_check to reject. */
void mesh_repair(mesh *m);

#endif
