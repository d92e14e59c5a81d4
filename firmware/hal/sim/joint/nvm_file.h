/* nvm_file.h - the sim HAL's non-volatile store: a file (or RAM when no
 * path is given). Writes are pwrite + fdatasync: durable on return. A new
 * file is filled with 0xFF like erased flash. */
#ifndef NVM_FILE_H
#define NVM_FILE_H

#include <stdint.h>

typedef struct nvm_file {
    int fd;            /* -1: RAM */
    uint32_t size;
    uint8_t *ram;
} nvm_file_t;

/** 0 or negative errno; *err a one-line reason. */
int nvm_file_open(nvm_file_t *n, const char *path, uint32_t size, const char **err);
void nvm_file_close(nvm_file_t *n);
int nvm_file_read(nvm_file_t *n, uint32_t off, void *buf, uint32_t len);
int nvm_file_write(nvm_file_t *n, uint32_t off, const void *buf, uint32_t len);

#endif /* NVM_FILE_H */
