/*
 * hcan_shm_layout.h - the layout of an shm port's segment (hcan_shm.c; not a
 * public API: tests poke at it to play a writer that is not hcan). Every
 * process of a run maps the same build's layout: HCAN_SHM_VERSION, the slot
 * count and the record size are checked when a participant attaches.
 */
#ifndef HCAN_SHM_LAYOUT_H
#define HCAN_SHM_LAYOUT_H

#include <stdatomic.h>
#include <stdint.h>

#define HCAN_SHM_MAGIC 0x314d5348u  /* "HSM1" */
#define HCAN_SHM_VERSION 2u  /* 2: the run's tick bell and ACK countdown */
#define HCAN_SHM_SLOTS 2048u        /* records per ring; > HUB_IN_MAX frames in one tick */
#define HCAN_SHM_DIR "/dev/shm"     /* where glibc's shm_open puts names */
#define HCAN_SHM_LOCK_OWNER 0       /* byte held by the plant */
#define HCAN_SHM_LOCK_NODE 1        /* byte held by the participant */
#define HCAN_SHM_SLICE_US 200000    /* a node re-checks that the plant lives this often */
#define HCAN_CACHELINE 64
#define HCAN_SHM_GROUP_NAME 64      /* "/NAME" of the leader segment, NUL-terminated */

/* ring.waiting: where a sleeping consumer sleeps (0: it does not) */
#define HCAN_SHM_WAIT_RING 1u       /* on the ring's own bell */
#define HCAN_SHM_WAIT_GROUP 2u      /* on the leader's tick_bell, with its group_bit */

/* A frame as python-can's Message has it: id with HAL_CAN_*_FLAG, dlc,
 * data, and the sender's wall-clock timestamp (s). src: the sender's
 * token (hcan_last_source). */
typedef struct hcan_shm_rec {
    uint32_t id;
    uint8_t dlc;
    uint8_t pad[3];
    uint8_t data[8];
    uint32_t src;
    uint32_t pad2;
    double ts_s;
} hcan_shm_rec_t;

typedef struct hcan_shm_ring {
    _Alignas(HCAN_CACHELINE) _Atomic uint32_t head; /* written by the producer */
    _Alignas(HCAN_CACHELINE) _Atomic uint32_t tail; /* written by the consumer */
    _Alignas(HCAN_CACHELINE) _Atomic uint32_t bell; /* futex: bumped on a wake */
    _Atomic uint32_t waiting;                      /* consumer sleeps or is about to */
    _Alignas(HCAN_CACHELINE) hcan_shm_rec_t rec[HCAN_SHM_SLOTS];
} hcan_shm_ring_t;

/* The run's doorbells (hcan_shm_group_open in hcan_shm.h): the plant names
 * in every port's segment one leader segment (its first port's) whose
 * tick_bell all idle participants sleep on, each with its port's bit
 * (FUTEX_WAIT_BITSET), so that one FUTEX_WAKE_BITSET wakes every port due;
 * and acks_left, the done frames (SIM_ACK) still owed this tick: the
 * participant whose done frame takes it to 0 wakes the plant. */
struct hcan_shm_seg {
    uint32_t magic;
    uint32_t version;
    uint32_t slots;
    uint32_t rec_size;
    _Atomic uint32_t group_set;               /* 1: the fields below are valid */
    uint32_t group_bit;                       /* this port's bit in tick_bell waits */
    uint32_t done_id;                         /* a frame with this id counts down acks_left */
    uint32_t pad;
    char group_name[HCAN_SHM_GROUP_NAME];     /* the leader ("/NAME"; may be this segment) */
    /* used in the leader segment only */
    _Alignas(HCAN_CACHELINE) _Atomic uint32_t tick_bell; /* futex: bumped per group wake */
    _Alignas(HCAN_CACHELINE) _Atomic int32_t acks_left;  /* futex: the plant sleeps on it */
    _Atomic uint32_t plant_waiting;                      /* the plant sleeps or is about to */
    hcan_shm_ring_t down; /* plant -> node */
    hcan_shm_ring_t up;   /* node -> plant */
};

#endif /* HCAN_SHM_LAYOUT_H */
