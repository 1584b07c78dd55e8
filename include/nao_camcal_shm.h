/*
 * nao_camcal_shm.h - the joint sample nao-camcal reads from POSIX shared memory.
 *
 * Layout version 1; the full contract is docs/shm-abi.md. One object, default name
 * "/nao_camcal", exactly sizeof(struct nao_camcal_shm) = 240 bytes, little-endian, naturally
 * aligned (the same layout on x86_64 and i386; the asserts below check it). The writer keeps
 * it consistent with a seqlock: `sequence` is odd while a sample is being written.
 *
 * Publish from your framework's sensor loop (C or C++, gcc or clang):
 *
 *   #include <fcntl.h>
 *   #include <sys/mman.h>
 *   #include <unistd.h>
 *   #include "nao_camcal_shm.h"
 *
 *   // once, at start-up
 *   shm_unlink(NAO_CAMCAL_SHM_NAME);
 *   int fd = shm_open(NAO_CAMCAL_SHM_NAME, O_CREAT | O_EXCL | O_RDWR, 0644);
 *   ftruncate(fd, sizeof(struct nao_camcal_shm));
 *   struct nao_camcal_shm *shm = mmap(NULL, sizeof *shm, PROT_READ | PROT_WRITE,
 *                                     MAP_SHARED, fd, 0);  // C++: cast the result
 *   close(fd);
 *   nao_camcal_shm_init(shm);
 *
 *   // every LoLA cycle, with the values LoLA just sent (Position, Angles, Touch)
 *   nao_camcal_shm_begin_write(shm);
 *   shm->timestamp_ns = nao_camcal_shm_now_ns();
 *   memcpy(shm->positions, position, sizeof shm->positions);
 *   memcpy(shm->imu_angles, angles, sizeof shm->imu_angles);
 *   shm->imu_valid = 1;
 *   memcpy(shm->touch, touch, sizeof shm->touch);
 *   nao_camcal_shm_end_write(shm);
 *
 *   // at exit
 *   munmap(shm, sizeof *shm);
 *   shm_unlink(NAO_CAMCAL_SHM_NAME);
 *
 * Ids (head_id, body_id) may be written once after nao_camcal_shm_init or inside every write;
 * they are NUL-terminated, at most 23 characters.
 */
#ifndef NAO_CAMCAL_SHM_H
#define NAO_CAMCAL_SHM_H

/* clock_gettime needs POSIX; under strict -std=c11 include this header first, or define
 * _POSIX_C_SOURCE yourself. */
#if !defined(_POSIX_C_SOURCE) && !defined(_GNU_SOURCE) && !defined(__cplusplus)
#define _POSIX_C_SOURCE 200809L
#endif

#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <time.h>

#define NAO_CAMCAL_SHM_NAME "/nao_camcal"
/* The bytes "NCCJ" read as a little-endian uint32_t. */
#define NAO_CAMCAL_SHM_MAGIC 0x4A43434Eu
#define NAO_CAMCAL_SHM_VERSION 1u
#define NAO_CAMCAL_SHM_SIZE 240u
#define NAO_CAMCAL_SHM_JOINTS 25 /* LoLA joint order: HeadYaw, HeadPitch, LShoulderPitch, ... */
#define NAO_CAMCAL_SHM_TOUCHES 14 /* LoLA touch order: ChestBoard/Button, Head/Touch/Front, ... */
#define NAO_CAMCAL_SHM_ID_BYTES 24

struct nao_camcal_shm {
  uint32_t magic;        /*   0: NAO_CAMCAL_SHM_MAGIC, written last by nao_camcal_shm_init */
  uint32_t version;      /*   4: NAO_CAMCAL_SHM_VERSION */
  uint32_t struct_size;  /*   8: NAO_CAMCAL_SHM_SIZE */
  uint32_t sequence;     /*  12: seqlock; 0 = never written, odd = write in progress */
  uint64_t timestamp_ns; /*  16: clock_gettime(CLOCK_MONOTONIC) of the sample, ns */
  float positions[NAO_CAMCAL_SHM_JOINTS]; /*  24: joint angles, rad, LoLA "Position" */
  float imu_angles[2];   /* 124: torso roll, pitch, rad, LoLA "Angles" */
  uint32_t imu_valid;    /* 132: 1 = imu_angles hold a measurement, 0 = none */
  float touch[NAO_CAMCAL_SHM_TOUCHES]; /* 136: LoLA "Touch"; >= 0.5 is pressed */
  char head_id[NAO_CAMCAL_SHM_ID_BYTES]; /* 192: LoLA RobotConfig FullHeadId, NUL-padded */
  char body_id[NAO_CAMCAL_SHM_ID_BYTES]; /* 216: LoLA RobotConfig BodyId, NUL-padded */
};

#ifdef __cplusplus
#define NAO_CAMCAL_SHM_ASSERT(c, m) static_assert(c, m)
#else
#define NAO_CAMCAL_SHM_ASSERT(c, m) _Static_assert(c, m)
#endif
NAO_CAMCAL_SHM_ASSERT(sizeof(struct nao_camcal_shm) == NAO_CAMCAL_SHM_SIZE, "layout size");
NAO_CAMCAL_SHM_ASSERT(offsetof(struct nao_camcal_shm, sequence) == 12, "sequence offset");
NAO_CAMCAL_SHM_ASSERT(offsetof(struct nao_camcal_shm, timestamp_ns) == 16, "timestamp offset");
NAO_CAMCAL_SHM_ASSERT(offsetof(struct nao_camcal_shm, positions) == 24, "positions offset");
NAO_CAMCAL_SHM_ASSERT(offsetof(struct nao_camcal_shm, imu_angles) == 124, "imu offset");
NAO_CAMCAL_SHM_ASSERT(offsetof(struct nao_camcal_shm, imu_valid) == 132, "imu_valid offset");
NAO_CAMCAL_SHM_ASSERT(offsetof(struct nao_camcal_shm, touch) == 136, "touch offset");
NAO_CAMCAL_SHM_ASSERT(offsetof(struct nao_camcal_shm, head_id) == 192, "head_id offset");
NAO_CAMCAL_SHM_ASSERT(offsetof(struct nao_camcal_shm, body_id) == 216, "body_id offset");

/* CLOCK_MONOTONIC in nanoseconds: the only clock nao-camcal accepts. */
static inline uint64_t nao_camcal_shm_now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}

/* Zeroes a freshly mapped object and writes the header, magic last. */
static inline void nao_camcal_shm_init(struct nao_camcal_shm *shm) {
  memset(shm, 0, sizeof *shm);
  shm->version = NAO_CAMCAL_SHM_VERSION;
  shm->struct_size = NAO_CAMCAL_SHM_SIZE;
  __atomic_store_n(&shm->magic, NAO_CAMCAL_SHM_MAGIC, __ATOMIC_RELEASE);
}

/* Makes `sequence` odd; write the payload after this call. */
static inline void nao_camcal_shm_begin_write(struct nao_camcal_shm *shm) {
  uint32_t seq = __atomic_load_n(&shm->sequence, __ATOMIC_RELAXED);
  __atomic_store_n(&shm->sequence, seq + 1u, __ATOMIC_RELAXED);
  __atomic_thread_fence(__ATOMIC_RELEASE);
}

/* Makes `sequence` even again (skipping 0 on wrap-around): the sample is published. */
static inline void nao_camcal_shm_end_write(struct nao_camcal_shm *shm) {
  uint32_t seq = __atomic_load_n(&shm->sequence, __ATOMIC_RELAXED) + 1u;
  __atomic_thread_fence(__ATOMIC_RELEASE);
  __atomic_store_n(&shm->sequence, seq == 0u ? 2u : seq, __ATOMIC_RELAXED);
}

#endif /* NAO_CAMCAL_SHM_H */
