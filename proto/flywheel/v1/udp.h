/* flywheel-hil's UDP fast link, version 1: the fast sample out and the command in as fixed-layout
 * little-endian datagrams, for controllers that cannot run zenoh (C on a DSP or microcontroller,
 * a Simulink Real-Time or dSPACE model's UDP blocks). Everything else (describe, faults, control,
 * ground truth, status) stays on zenoh. The timing contract is the zenoh link's
 * (docs/controller-guide.md): the answer to sample k drives tick k + d; the rig arms on sample 0.
 *
 * Byte layout, every field little-endian, no padding (offsets in bytes):
 *
 *   sample, rig -> controller, FWH_SAMPLE_BYTES = 176
 *     0  u32  magic            FWH_SAMPLE_MAGIC ("FWHS")
 *     4  u16  version          FWH_UDP_VERSION
 *     6  u16  kind             FWH_KIND_SAMPLE
 *     8  u64  rig_hash         fwh_id_hash(rig id)
 *    16  u64  epoch            incremented by every reset; ticks restart at 0
 *    24  u64  tick             the sample's number k in its epoch: the state at t = k / tick rate
 *    32  f64  sim_time_s       simulated time of the sample [s]
 *    40  u32  flags            FWH_SAMPLE_KEYPHASOR, FWH_SAMPLE_REPEAT
 *    44  f64  probe_v[5]       proximity probes [V], axis order top_x, top_y, bottom_x, bottom_y,
 *                              axial; NaN marks a dropout
 *    84  f64  coil_current_a[10]  coil currents [A], per axis the + coil then the - coil
 *   164  f64  speed_rev_per_min   rotor speed [rev/min]; NaN marks a dropout
 *   172  u32  crc32            IEEE 802.3 CRC-32 of bytes 0..172
 *
 *   command, controller -> rig, FWH_COMMAND_BYTES = 88
 *     0  u32  magic            FWH_COMMAND_MAGIC ("FWHC")
 *     4  u16  version          FWH_UDP_VERSION
 *     6  u16  kind             FWH_KIND_COMMAND
 *     8  u64  rig_hash         fwh_id_hash(rig id)
 *    16  u64  controller_hash  fwh_id_hash(controller id): the rig drives only from the id it
 *                              armed with, and only from that controller's source address
 *    24  u64  epoch            the epoch of the sample answered
 *    32  u64  answers_tick     the tick of the sample answered
 *    40  f64  control_current_a[5]  control current per axis [A]; the rig adds +/- the bias
 *    80  u32  flags            0
 *    84  u32  crc32            IEEE 802.3 CRC-32 of bytes 0..84
 *
 * Only <stdint.h>, <stddef.h> and <string.h>: no allocation, no I/O. The Rust side
 * (src/transport/udp_wire.rs) is tested against this file: a C program built from it encodes
 * and decodes against the rig's own encoder and decoder. */
#ifndef FLYWHEEL_HIL_UDP_H
#define FLYWHEEL_HIL_UDP_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define FWH_UDP_VERSION 1u
#define FWH_SAMPLE_MAGIC 0x53485746u  /* "FWHS" little-endian */
#define FWH_COMMAND_MAGIC 0x43485746u /* "FWHC" little-endian */
#define FWH_KIND_SAMPLE 1u
#define FWH_KIND_COMMAND 2u
#define FWH_AXES 5
#define FWH_SAMPLE_BYTES 176u
#define FWH_COMMAND_BYTES 88u

#define FWH_SAMPLE_KEYPHASOR 0x1u /* a once-per-revolution mark fell within the tick */
#define FWH_SAMPLE_REPEAT 0x2u    /* sent again while the rig waits for its answer */

/* What decoding can find wrong, in the order it is checked. */
enum fwh_error {
    FWH_OK = 0,
    FWH_ERR_LENGTH = -1,
    FWH_ERR_MAGIC = -2,
    FWH_ERR_VERSION = -3,
    FWH_ERR_KIND = -4,
    FWH_ERR_CRC = -5,
};

typedef struct {
    uint64_t rig_hash;
    uint64_t epoch;
    uint64_t tick;
    double sim_time_s;
    uint32_t flags;
    double probe_v[FWH_AXES];
    double coil_current_a[2 * FWH_AXES];
    double speed_rev_per_min;
} fwh_sample;

typedef struct {
    uint64_t rig_hash;
    uint64_t controller_hash;
    uint64_t epoch;
    uint64_t answers_tick;
    double control_current_a[FWH_AXES];
    uint32_t flags;
} fwh_command;

/* FNV-1a, 64 bit, of an id's bytes (the rig id, the controller id). */
static inline uint64_t fwh_id_hash(const char *id) {
    uint64_t h = 0xcbf29ce484222325ull;
    for (const unsigned char *p = (const unsigned char *)id; *p; ++p) {
        h ^= *p;
        h *= 0x100000001b3ull;
    }
    return h;
}

/* IEEE 802.3 CRC-32 (reflected, polynomial 0xEDB88320, initial and final 0xFFFFFFFF), bitwise:
 * small enough for any target. */
static inline uint32_t fwh_crc32(const uint8_t *p, size_t n) {
    uint32_t c = 0xffffffffu;
    for (size_t i = 0; i < n; ++i) {
        c ^= p[i];
        for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
    }
    return c ^ 0xffffffffu;
}

static inline void fwh_put_u16(uint8_t *b, uint16_t v) {
    b[0] = (uint8_t)v;
    b[1] = (uint8_t)(v >> 8);
}
static inline void fwh_put_u32(uint8_t *b, uint32_t v) {
    for (int i = 0; i < 4; ++i) b[i] = (uint8_t)(v >> (8 * i));
}
static inline void fwh_put_u64(uint8_t *b, uint64_t v) {
    for (int i = 0; i < 8; ++i) b[i] = (uint8_t)(v >> (8 * i));
}
static inline void fwh_put_f64(uint8_t *b, double v) {
    uint64_t u;
    memcpy(&u, &v, 8);
    fwh_put_u64(b, u);
}
static inline uint16_t fwh_get_u16(const uint8_t *b) { return (uint16_t)(b[0] | (b[1] << 8)); }
static inline uint32_t fwh_get_u32(const uint8_t *b) {
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= (uint32_t)b[i] << (8 * i);
    return v;
}
static inline uint64_t fwh_get_u64(const uint8_t *b) {
    uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= (uint64_t)b[i] << (8 * i);
    return v;
}
static inline double fwh_get_f64(const uint8_t *b) {
    uint64_t u = fwh_get_u64(b);
    double v;
    memcpy(&v, &u, 8);
    return v;
}

static inline int fwh_check(const uint8_t *b, size_t n, size_t want, uint32_t magic, uint16_t kind) {
    if (n != want) return FWH_ERR_LENGTH;
    if (fwh_get_u32(b) != magic) return FWH_ERR_MAGIC;
    if (fwh_get_u16(b + 4) != FWH_UDP_VERSION) return FWH_ERR_VERSION;
    if (fwh_get_u16(b + 6) != kind) return FWH_ERR_KIND;
    if (fwh_get_u32(b + want - 4) != fwh_crc32(b, want - 4)) return FWH_ERR_CRC;
    return FWH_OK;
}

/* Writes `s` into `b` (FWH_SAMPLE_BYTES); returns the length. */
static inline size_t fwh_encode_sample(const fwh_sample *s, uint8_t b[FWH_SAMPLE_BYTES]) {
    fwh_put_u32(b, FWH_SAMPLE_MAGIC);
    fwh_put_u16(b + 4, FWH_UDP_VERSION);
    fwh_put_u16(b + 6, FWH_KIND_SAMPLE);
    fwh_put_u64(b + 8, s->rig_hash);
    fwh_put_u64(b + 16, s->epoch);
    fwh_put_u64(b + 24, s->tick);
    fwh_put_f64(b + 32, s->sim_time_s);
    fwh_put_u32(b + 40, s->flags);
    for (int k = 0; k < FWH_AXES; ++k) fwh_put_f64(b + 44 + 8 * k, s->probe_v[k]);
    for (int k = 0; k < 2 * FWH_AXES; ++k) fwh_put_f64(b + 84 + 8 * k, s->coil_current_a[k]);
    fwh_put_f64(b + 164, s->speed_rev_per_min);
    fwh_put_u32(b + 172, fwh_crc32(b, 172));
    return FWH_SAMPLE_BYTES;
}

/* Reads a sample datagram of `n` bytes; FWH_OK or what is wrong with it. */
static inline int fwh_decode_sample(const uint8_t *b, size_t n, fwh_sample *s) {
    int e = fwh_check(b, n, FWH_SAMPLE_BYTES, FWH_SAMPLE_MAGIC, FWH_KIND_SAMPLE);
    if (e != FWH_OK) return e;
    s->rig_hash = fwh_get_u64(b + 8);
    s->epoch = fwh_get_u64(b + 16);
    s->tick = fwh_get_u64(b + 24);
    s->sim_time_s = fwh_get_f64(b + 32);
    s->flags = fwh_get_u32(b + 40);
    for (int k = 0; k < FWH_AXES; ++k) s->probe_v[k] = fwh_get_f64(b + 44 + 8 * k);
    for (int k = 0; k < 2 * FWH_AXES; ++k) s->coil_current_a[k] = fwh_get_f64(b + 84 + 8 * k);
    s->speed_rev_per_min = fwh_get_f64(b + 164);
    return FWH_OK;
}

/* Writes `c` into `b` (FWH_COMMAND_BYTES); returns the length. */
static inline size_t fwh_encode_command(const fwh_command *c, uint8_t b[FWH_COMMAND_BYTES]) {
    fwh_put_u32(b, FWH_COMMAND_MAGIC);
    fwh_put_u16(b + 4, FWH_UDP_VERSION);
    fwh_put_u16(b + 6, FWH_KIND_COMMAND);
    fwh_put_u64(b + 8, c->rig_hash);
    fwh_put_u64(b + 16, c->controller_hash);
    fwh_put_u64(b + 24, c->epoch);
    fwh_put_u64(b + 32, c->answers_tick);
    for (int k = 0; k < FWH_AXES; ++k) fwh_put_f64(b + 40 + 8 * k, c->control_current_a[k]);
    fwh_put_u32(b + 80, c->flags);
    fwh_put_u32(b + 84, fwh_crc32(b, 84));
    return FWH_COMMAND_BYTES;
}

/* Reads a command datagram of `n` bytes; FWH_OK or what is wrong with it. */
static inline int fwh_decode_command(const uint8_t *b, size_t n, fwh_command *c) {
    int e = fwh_check(b, n, FWH_COMMAND_BYTES, FWH_COMMAND_MAGIC, FWH_KIND_COMMAND);
    if (e != FWH_OK) return e;
    c->rig_hash = fwh_get_u64(b + 8);
    c->controller_hash = fwh_get_u64(b + 16);
    c->epoch = fwh_get_u64(b + 24);
    c->answers_tick = fwh_get_u64(b + 32);
    for (int k = 0; k < FWH_AXES; ++k) c->control_current_a[k] = fwh_get_f64(b + 40 + 8 * k);
    c->flags = fwh_get_u32(b + 80);
    return FWH_OK;
}

#endif /* FLYWHEEL_HIL_UDP_H */
