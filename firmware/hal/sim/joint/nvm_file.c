/* nvm_file.c - file-backed (or RAM) non-volatile store. */
#include "nvm_file.h"

#include <errno.h>
#include <fcntl.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

int nvm_file_open(nvm_file_t *n, const char *path, uint32_t size, const char **err)
{
    n->fd = -1;
    n->size = size;
    n->ram = NULL;
    if (!path) {
        n->ram = malloc(size);
        if (!n->ram) {
            *err = "out of memory";
            return -ENOMEM;
        }
        memset(n->ram, 0xFF, size);
        return 0;
    }
    int fd = open(path, O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) {
        *err = strerror(errno);
        return -errno;
    }
    struct stat st;
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        close(fd);
        *err = "not a regular file";
        return -EINVAL;
    }
    if ((uint64_t)st.st_size < size) {
        /* Extend with 0xFF (erased flash), keep what is there. */
        uint8_t ff[512];
        memset(ff, 0xFF, sizeof ff);
        for (uint64_t off = (uint64_t)st.st_size; off < size;) {
            size_t k = size - off < sizeof ff ? (size_t)(size - off) : sizeof ff;
            ssize_t w = pwrite(fd, ff, k, (off_t)off);
            if (w <= 0) {
                *err = strerror(errno);
                close(fd);
                return -EIO;
            }
            off += (uint64_t)w;
        }
        if (fdatasync(fd) != 0) {
            *err = strerror(errno);
            close(fd);
            return -EIO;
        }
    }
    n->fd = fd;
    return 0;
}

void nvm_file_close(nvm_file_t *n)
{
    if (n->fd >= 0) close(n->fd);
    free(n->ram);
    n->fd = -1;
    n->ram = NULL;
}

int nvm_file_read(nvm_file_t *n, uint32_t off, void *buf, uint32_t len)
{
    if ((uint64_t)off + len > n->size) return -EINVAL;
    if (n->ram) {
        memcpy(buf, n->ram + off, len);
        return 0;
    }
    uint8_t *p = buf;
    while (len > 0) {
        ssize_t r = pread(n->fd, p, len, (off_t)off);
        if (r < 0 && errno == EINTR) continue;
        if (r <= 0) return -EIO;
        p += r;
        off += (uint32_t)r;
        len -= (uint32_t)r;
    }
    return 0;
}

int nvm_file_write(nvm_file_t *n, uint32_t off, const void *buf, uint32_t len)
{
    if ((uint64_t)off + len > n->size) return -EINVAL;
    if (n->ram) {
        memcpy(n->ram + off, buf, len);
        return 0;
    }
    const uint8_t *p = buf;
    while (len > 0) {
        ssize_t w = pwrite(n->fd, p, len, (off_t)off);
        if (w < 0 && errno == EINTR) continue;
        if (w <= 0) return -EIO;
        p += w;
        off += (uint32_t)w;
        len -= (uint32_t)w;
    }
    return fdatasync(n->fd) == 0 ? 0 : -EIO;
}
