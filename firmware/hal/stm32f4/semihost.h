/*
 * semihost.h - ARM semihosting (bkpt 0xAB) for the golden-vector image
 * under qemu-system-arm -semihosting-config enable=on,target=native.
 */
#ifndef SEMIHOST_H
#define SEMIHOST_H

/** Write a NUL-terminated string to the host's stdout. */
void semihost_write0(const char *s);
/** Stop the emulator: status 0 = ADP_Stopped_ApplicationExit (qemu exits 0),
 *  anything else = ADP_Stopped_RunTimeErrorUnknown (qemu exits 1). */
_Noreturn void semihost_exit(int status);

#endif /* SEMIHOST_H */
