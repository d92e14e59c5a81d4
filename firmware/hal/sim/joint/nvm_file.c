/* nvm_file.c - file-backed (or RAM) non-volatile store. */
#include "nvm_file.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "jc_store.h"

#define NVM_FILE_MAX (2u * JC_STORE_SLOT_SIZE) /* the largest store checked before use */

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
    /* An existing file is written only when it is a store (magic and layout
     * version, or erased): a user's text file given by mistake stays intact. */
    int fd = open(path, O_RDWR | O_CLOEXEC | O_NOCTTY | O_NONBLOCK);
    if (fd < 0 && errno == ENOENT) fd = open(path, O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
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
    (void)fcntl(fd, F_SETFL, 0);
    if (st.st_size != 0) {
        static uint8_t img[NVM_FILE_MAX];
        ssize_t r = (uint64_t)st.st_size == size && size <= sizeof img ? pread(fd, img, size, 0)
                                                                       : -1;
        if (r != (ssize_t)size || jc_store_file_check(img, size) != 0) {
            close(fd);
            static char msg[160];
            snprintf(msg, sizeof msg,
                     "not a joint_ctrl store (a new file, or %u bytes with magic 0x%08x layout "
                     "%u): left untouched", (unsigned)size, (unsigned)JC_STORE_MAGIC,
                     (unsigned)JC_STORE_LAYOUT);
            *err = msg;
            return -EINVAL;
        }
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
