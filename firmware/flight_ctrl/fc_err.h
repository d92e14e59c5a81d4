/* fc_err.h - negative errno values for the freestanding flight controller
 * (same numbers as Linux <errno.h>, which a freestanding build may not have). */
#ifndef FC_ERR_H
#define FC_ERR_H
#define FC_EAGAIN 11
#define FC_EINVAL 22
#define FC_ENOSPC 28
#define FC_ERANGE 34
#define FC_EPROTO 71
#define FC_EBADMSG 74
#define FC_EMSGSIZE 90
#define FC_ETIMEDOUT 110
#define FC_EBUSY 16
#endif
