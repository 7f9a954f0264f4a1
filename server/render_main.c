/* render_main.c — `primshade-render`, the render process that the daemon runs for each
 * worker (server/rproc.c spawns it, server/rproc_child.c is its side of the wire).
 *
 * Why a binary of its own: it links GL (EGL, OSMesa through the loader), the renderer and
 * the style module and nothing else (no OpenImageIO, assimp, libmicrohttpd or curl), so it
 * starts in milliseconds and each render process holds only what drawing needs. It is
 * installed beside `primshade`; without it the daemon runs itself
 * (`primshade serve --render-child`) the same way.
 *
 * Does: the child's side only, with the arguments the daemon gives. Does NOT: serve,
 * encode, import, or take arguments from people (run by hand it says so and exits 2).
 */
#include <stdio.h>
#include <string.h>

#include "rproc.h"

int main(int argc, char **argv)
{
    if (argc < 2 || strcmp(argv[1], "--render-child") != 0) {
        fprintf(stderr, "primshade-render: the render process of `primshade serve`, run by it (internal)\n");
        return 2;
    }
    return rproc_child_main(argc - 1, argv + 1);
}
