/* thumb_fs.c — output folders and atomic writes for `primshade thumbnails` (see thumb_fs.h). */
#include "thumb_fs.h"

#include <errno.h>
#include <fcntl.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

ps_code thumb_fs_mkdirs(const char *dir, ps_error *err)
{
    size_t n = strlen(dir);
    if (n == 0) return PS_OK;
    char *p = malloc(n + 1);
    if (!p) return ps_error_set(err, PS_ERR_NOMEM, NULL, "out of memory");
    memcpy(p, dir, n + 1);
    while (n > 1 && p[n - 1] == '/') p[--n] = '\0';
    /* Walk the components left to right; EEXIST is fine (a concurrent writer, or an
     * existing folder), anything else names the component that failed. */
    for (char *s = p + 1;; s++) {
        char c = *s;
        if (c != '/' && c != '\0') continue;
        *s = '\0';
        if (mkdir(p, 0777) != 0 && errno != EEXIST) {
            ps_code rc = ps_error_set(err, errno == ENOSPC ? PS_ERR_NO_SPACE : PS_ERR_IO, NULL,
                                      "cannot create folder %.200s: %s", p, strerror(errno));
            free(p);
            return rc;
        }
        struct stat st;
        if (stat(p, &st) != 0 || !S_ISDIR(st.st_mode)) {
            ps_code rc = ps_error_set(err, PS_ERR_IO, NULL, "%.200s exists and is not a folder", p);
            free(p);
            return rc;
        }
        *s = c;
        if (c == '\0') break;
    }
    free(p);
    return PS_OK;
}

ps_code thumb_fs_mkparents(const char *path, ps_error *err)
{
    const char *slash = strrchr(path, '/');
    if (!slash || slash == path) return PS_OK;
    size_t n = (size_t)(slash - path);
    char *dir = malloc(n + 1);
    if (!dir) return ps_error_set(err, PS_ERR_NOMEM, NULL, "out of memory");
    memcpy(dir, path, n);
    dir[n] = '\0';
    ps_code rc = thumb_fs_mkdirs(dir, err);
    free(dir);
    return rc;
}

static ps_code thumb_fs_errno(ps_error *err, const char *what, const char *path, int e)
{
    return ps_error_set(err, e == ENOSPC || e == EDQUOT ? PS_ERR_NO_SPACE : PS_ERR_IO, NULL, "cannot %s %.200s: %s",
                        what, path, strerror(e));
}

ps_code thumb_fs_write_atomic(const char *path, const void *data, size_t len, bool sync, ps_error *err)
{
    /* A counter keeps the temporary names of concurrent writers apart within one process;
     * the pid keeps them apart between processes sharing an output folder. */
    static atomic_uint thumb_fs_seq;
    unsigned seq = atomic_fetch_add(&thumb_fs_seq, 1u);
    size_t n = strlen(path) + 48;
    char *tmp = malloc(n);
    if (!tmp) return ps_error_set(err, PS_ERR_NOMEM, NULL, "out of memory");
    snprintf(tmp, n, "%s.tmp.%ld.%u", path, (long)getpid(), seq);

    int fd = open(tmp, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd < 0) {
        ps_code rc = thumb_fs_errno(err, "write", path, errno);
        free(tmp);
        return rc;
    }
    const unsigned char *p = data;
    size_t left = len;
    int e = 0;
    while (left > 0) {
        ssize_t w = write(fd, p, left);
        if (w < 0) {
            if (errno == EINTR) continue;
            e = errno;
            break;
        }
        p += w;
        left -= (size_t)w;
    }
    if (!e && sync && fsync(fd) != 0) e = errno;
    if (close(fd) != 0 && !e) e = errno;
    if (!e && rename(tmp, path) != 0) e = errno;
    if (e) {
        unlink(tmp);
        free(tmp);
        return thumb_fs_errno(err, "write", path, e);
    }
    free(tmp);
    return PS_OK;
}

long long thumb_fs_file_size(const char *path)
{
    struct stat st;
    if (stat(path, &st) != 0 || !S_ISREG(st.st_mode)) return -1;
    return (long long)st.st_size;
}
