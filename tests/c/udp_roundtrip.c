/* Reads a sample datagram and a damaged copy from argv[1], argv[2]; prints what it decoded; then
 * writes a command built from fixed values to argv[3]. The Rust side checks every line. */
#include <stdio.h>
#include <stdlib.h>

#include "udp.h"

static size_t slurp(const char *path, uint8_t *buf, size_t cap) {
    FILE *f = fopen(path, "rb");
    if (!f) {
        perror(path);
        exit(2);
    }
    size_t n = fread(buf, 1, cap, f);
    fclose(f);
    return n;
}

int main(int argc, char **argv) {
    if (argc != 4) return 2;
    uint8_t buf[512];
    size_t n = slurp(argv[1], buf, sizeof buf);
    fwh_sample s;
    int e = fwh_decode_sample(buf, n, &s);
    printf("decode %d\n", e);
    printf("rig_hash %llu\nepoch %llu\ntick %llu\nflags %u\n", (unsigned long long)s.rig_hash,
           (unsigned long long)s.epoch, (unsigned long long)s.tick, s.flags);
    printf("sim_time_s %.17g\nspeed %.17g\n", s.sim_time_s, s.speed_rev_per_min);
    for (int k = 0; k < FWH_AXES; ++k) printf("probe %d %.17g\n", k, s.probe_v[k]);
    for (int k = 0; k < 2 * FWH_AXES; ++k) printf("coil %d %.17g\n", k, s.coil_current_a[k]);
    n = slurp(argv[2], buf, sizeof buf);
    printf("damaged %d\n", fwh_decode_sample(buf, n, &s));
    printf("short %d\n", fwh_decode_sample(buf, n - 1, &s));
    printf("crc %u\n", fwh_crc32((const uint8_t *)"123456789", 9));
    printf("hash %llu\n", (unsigned long long)fwh_id_hash("c-controller"));

    fwh_command c = {0};
    c.rig_hash = fwh_id_hash("udp-rig");
    c.controller_hash = fwh_id_hash("c-controller");
    c.epoch = 5;
    c.answers_tick = 123456789012ull;
    for (int k = 0; k < FWH_AXES; ++k) c.control_current_a[k] = 0.125 * (k + 1) - 0.5;
    uint8_t out[FWH_COMMAND_BYTES];
    size_t m = fwh_encode_command(&c, out);
    FILE *f = fopen(argv[3], "wb");
    if (!f || fwrite(out, 1, m, f) != m) return 3;
    fclose(f);
    /* And its own command decodes back. */
    fwh_command back = {0};
    int decoded = fwh_decode_command(out, m, &back);
    printf("command %d %llu\n", decoded, (unsigned long long)back.answers_tick);
    return 0;
}
