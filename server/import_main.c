/* import_main.c — `primshade-import`, the mesh importer that the daemon runs in a child
 * process for every upload and library mesh (server/sandbox.c, both sides of the wire).
 *
 * Why a binary of its own: it links assimp and the mesh module and nothing else (no
 * OpenImageIO, GL, libmicrohttpd or curl), so an exec costs a few milliseconds instead of
 * the quarter of a second the dynamic linker spends on the daemon's 260 libraries; the
 * daemon pays that per cold mesh. It is installed beside `primshade`; without it the
 * daemon runs itself (`primshade serve --import-child`) the same way.
 *
 * Does: the child's side only, with the arguments the daemon gives. Does NOT: serve,
 * render, or take arguments from people (run by hand it says so and exits 2).
 */
#include <stdio.h>
#include <string.h>

#include "sandbox.h"

int main(int argc, char **argv)
{
    if (argc < 2 || strcmp(argv[1], "--import-child") != 0) {
        fprintf(stderr, "primshade-import: the mesh importer of `primshade serve`, run by it (internal)\n");
        return 2;
    }
    return sandbox_child_main(argc - 1, argv + 1);
}
