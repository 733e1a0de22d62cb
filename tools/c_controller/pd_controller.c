/* A magnetic-bearing controller in C for flywheel-hil's UDP fast link: libc, a socket, the link's
 * header (proto/flywheel/v1/udp.h) and a decentralised PD law with the reference controller's
 * gains (PID with the weight's feed-forward on the axial axis). What an embedded target runs.
 *
 *   cc -std=c99 -O2 -I proto/flywheel/v1 tools/c_controller/pd_controller.c -lm -o pd_controller
 *   ./pd_controller --rig 127.0.0.1:7600 --listen 7601 --rig-id rig-1 --controller-id c
 *
 * It answers every sample it receives with one command datagram to the rig (a repeated sample
 * gets the same answer again; a new epoch resets the law), and exits 0 once no sample has come
 * for --idle-exit seconds after the first (the rig's run ended), printing what it answered. */
#define _POSIX_C_SOURCE 200809L
#include <arpa/inet.h>
#include <errno.h>
#include <math.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include "udp.h"

typedef struct {
    double sens, offset, dt, alpha;
    double radial_kp, radial_kd, axial_kp, axial_kd, axial_ki, axial_ff, max_current;
    double last_x[FWH_AXES], deriv[FWH_AXES], integral;
    int started;
} pd_law;

static void pd_reset(pd_law *p) {
    memset(p->last_x, 0, sizeof p->last_x);
    memset(p->deriv, 0, sizeof p->deriv);
    p->integral = 0.0;
    p->started = 0;
}

/* The reference controller's law, sample by sample (src/rig/controller.rs). */
static void pd_step(pd_law *p, const double probe_v[FWH_AXES], double out[FWH_AXES]) {
    for (int k = 0; k < FWH_AXES; ++k) {
        double v = probe_v[k];
        double x = isfinite(v) ? (v - p->offset) / p->sens : p->last_x[k];
        double raw = p->started ? (x - p->last_x[k]) / p->dt : 0.0;
        p->deriv[k] = p->alpha * p->deriv[k] + (1.0 - p->alpha) * raw;
        p->last_x[k] = x;
        double i;
        if (k == FWH_AXES - 1) {
            p->integral += x * p->dt;
            i = -(p->axial_kp * x + p->axial_kd * p->deriv[k]) + p->axial_ff - p->axial_ki * p->integral;
        } else {
            i = -(p->radial_kp * x + p->radial_kd * p->deriv[k]);
        }
        out[k] = i > p->max_current ? p->max_current : (i < -p->max_current ? -p->max_current : i);
    }
    p->started = 1;
}

static int parse_addr(const char *text, struct sockaddr_in *a) {
    char host[64];
    const char *colon = strrchr(text, ':');
    if (!colon || (size_t)(colon - text) >= sizeof host) return -1;
    memcpy(host, text, (size_t)(colon - text));
    host[colon - text] = 0;
    memset(a, 0, sizeof *a);
    a->sin_family = AF_INET;
    a->sin_port = htons((uint16_t)atoi(colon + 1));
    return inet_pton(AF_INET, host, &a->sin_addr) == 1 ? 0 : -1;
}

static void usage(void) {
    fprintf(stderr, "usage: pd_controller --rig HOST:PORT --listen PORT --rig-id ID --controller-id ID "
                    "[--tick-rate HZ] [--idle-exit S]\n");
    exit(2);
}

int main(int argc, char **argv) {
    const char *rig = NULL, *rig_id = NULL, *controller_id = NULL;
    int listen_port = -1;
    double tick_rate = 10000.0, idle_exit = 2.0;
    for (int i = 1; i + 1 < argc; i += 2) {
        if (!strcmp(argv[i], "--rig")) rig = argv[i + 1];
        else if (!strcmp(argv[i], "--listen")) listen_port = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--rig-id")) rig_id = argv[i + 1];
        else if (!strcmp(argv[i], "--controller-id")) controller_id = argv[i + 1];
        else if (!strcmp(argv[i], "--tick-rate")) tick_rate = atof(argv[i + 1]);
        else if (!strcmp(argv[i], "--idle-exit")) idle_exit = atof(argv[i + 1]);
        else usage();
    }
    if (!rig || !rig_id || !controller_id || listen_port <= 0 || tick_rate <= 0.0) usage();
    struct sockaddr_in rig_addr, me;
    if (parse_addr(rig, &rig_addr) != 0) {
        fprintf(stderr, "--rig %s: expected IPv4:PORT\n", rig);
        return 2;
    }
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (fd < 0) {
        perror("socket");
        return 1;
    }
    memset(&me, 0, sizeof me);
    me.sin_family = AF_INET;
    me.sin_port = htons((uint16_t)listen_port);
    me.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (bind(fd, (struct sockaddr *)&me, sizeof me) != 0) {
        perror("bind");
        return 1;
    }
    struct timeval tv = {0, 100000};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);

    pd_law law = {7870.0, 0.0, 1.0 / tick_rate, 0.0, 9500.0, 7.0, 13550.0, 14.0, 67750.0, -1.066, 4.0,
                  {0}, {0}, 0.0, 0};
    law.alpha = exp(-2.0 * 3.14159265358979323846 * 2500.0 * law.dt);
    const uint64_t rig_hash = fwh_id_hash(rig_id);
    fwh_command cmd = {0};
    cmd.rig_hash = rig_hash;
    cmd.controller_hash = fwh_id_hash(controller_id);
    uint64_t epoch = UINT64_MAX, last_tick = 0, answered = 0, refused = 0;
    int have_last = 0;
    double idle = 0.0;
    uint8_t buf[512], out[FWH_COMMAND_BYTES];
    for (;;) {
        ssize_t n = recv(fd, buf, sizeof buf, 0);
        if (n < 0) {
            if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
                perror("recv");
                return 1;
            }
            idle += 0.1;
            if (answered > 0 && idle >= idle_exit) break;
            continue;
        }
        idle = 0.0;
        fwh_sample s;
        if (fwh_decode_sample(buf, (size_t)n, &s) != FWH_OK || s.rig_hash != rig_hash) {
            ++refused;
            continue;
        }
        if (s.epoch != epoch) {
            epoch = s.epoch;
            pd_reset(&law);
            have_last = 0;
        }
        /* A repeat of the sample last answered gets the same answer; older ones are late. */
        if (!(have_last && s.tick == last_tick)) {
            if (have_last && s.tick < last_tick) continue;
            pd_step(&law, s.probe_v, cmd.control_current_a);
            last_tick = s.tick;
            have_last = 1;
        }
        cmd.epoch = s.epoch;
        cmd.answers_tick = s.tick;
        size_t m = fwh_encode_command(&cmd, out);
        if (sendto(fd, out, m, 0, (struct sockaddr *)&rig_addr, sizeof rig_addr) != (ssize_t)m) {
            perror("sendto");
            return 1;
        }
        ++answered;
    }
    printf("{\"answered\": %llu, \"refused\": %llu, \"last_tick\": %llu, \"epoch\": %llu}\n",
           (unsigned long long)answered, (unsigned long long)refused, (unsigned long long)last_tick,
           (unsigned long long)epoch);
    close(fd);
    return 0;
}
