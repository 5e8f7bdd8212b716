/*
 * The C twin's test driver (a host program; it may use stdio, unlike
 * bbr_frame.c).
 *
 *   test_vectors            checks bbr_frame.c against the test vectors of
 *                           docs/protocol.md and a few refusals; exit 0 iff
 *                           every check passes.
 *   test_vectors encode     each stdin line a message (format below); prints
 *                           its wire bytes as hex, or "error <status>".
 *   test_vectors decode     each stdin line hex bytes, fed to one streaming
 *                           decoder; prints one line per frame that ended
 *                           (a message, or "error <status>"), then "end".
 *
 * Message lines, every number hexadecimal without 0x, floats as their
 * IEEE 754 bits, i32 as their u32 bits:
 *   imu <seq> <time_us> <gx> <gy> <gz> <ax> <ay> <az> <temp_c> <averaged>
 *   cmd <seq> <time_us> <mode> <enable> <sp1> <sp2> <sp3>
 *   fb  <seq> <time_us> <c1> <c2> <c3> <v1> <v2> <v3> <i1> <i2> <i3> <faults>
 *   hb  <seq> <time_us> <status> <rx_dropped>
 *
 * crates/frame/tests/c_implementation.rs builds and runs it.
 */
#include "bbr_frame.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define LINE_MAX_LEN 4096

static int checks_run = 0;
static int checks_failed = 0;

static void check(int ok, const char *what)
{
    checks_run++;
    if (!ok) {
        checks_failed++;
        fprintf(stderr, "FAILED: %s\n", what);
    }
}

/* Parses hex bytes separated by spaces; returns the count, or -1. */
static long parse_hex_bytes(const char *s, uint8_t *out, size_t cap)
{
    size_t n = 0;
    while (*s) {
        char *end;
        unsigned long v;
        while (*s == ' ' || *s == '\t' || *s == '\n' || *s == '\r') {
            s++;
        }
        if (!*s) {
            break;
        }
        v = strtoul(s, &end, 16);
        if (end == s || v > 0xFFul || n >= cap) {
            return -1;
        }
        out[n++] = (uint8_t)v;
        s = end;
    }
    return (long)n;
}

static void print_hex(FILE *f, const uint8_t *b, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        fprintf(f, i ? " %02x" : "%02x", b[i]);
    }
    fputc('\n', f);
}

static uint32_t bits_of(float v)
{
    uint32_t b;
    memcpy(&b, &v, sizeof b);
    return b;
}

static float float_of(uint32_t b)
{
    float v;
    memcpy(&v, &b, sizeof v);
    return v;
}

static void print_message(FILE *f, const bbr_frame *fr)
{
    int i;
    switch (fr->kind) {
    case BBR_KIND_IMU_SAMPLE: {
        const bbr_imu_sample *s = &fr->payload.imu_sample;
        fprintf(f, "imu %x %lx", fr->seq, (unsigned long)fr->device_time_us);
        for (i = 0; i < 3; i++) {
            fprintf(f, " %08lx", (unsigned long)bits_of(s->gyro_rad_s[i]));
        }
        for (i = 0; i < 3; i++) {
            fprintf(f, " %08lx", (unsigned long)bits_of(s->accel_m_s2[i]));
        }
        fprintf(f, " %08lx %x\n", (unsigned long)bits_of(s->temperature_c), s->averaged);
        break;
    }
    case BBR_KIND_MOTOR_COMMAND: {
        const bbr_motor_command *c = &fr->payload.motor_command;
        fprintf(f, "cmd %x %lx %x %x", fr->seq, (unsigned long)fr->device_time_us, c->mode,
                c->enable);
        for (i = 0; i < 3; i++) {
            fprintf(f, " %08lx", (unsigned long)bits_of(c->setpoint[i]));
        }
        fputc('\n', f);
        break;
    }
    case BBR_KIND_MOTOR_FEEDBACK: {
        const bbr_motor_feedback *m = &fr->payload.motor_feedback;
        fprintf(f, "fb %x %lx", fr->seq, (unsigned long)fr->device_time_us);
        for (i = 0; i < 3; i++) {
            uint32_t b;
            memcpy(&b, &m->encoder_counts[i], sizeof b);
            fprintf(f, " %lx", (unsigned long)b);
        }
        for (i = 0; i < 3; i++) {
            fprintf(f, " %08lx", (unsigned long)bits_of(m->velocity_rad_s[i]));
        }
        for (i = 0; i < 3; i++) {
            fprintf(f, " %08lx", (unsigned long)bits_of(m->current_a[i]));
        }
        fprintf(f, " %lx\n", (unsigned long)m->faults);
        break;
    }
    case BBR_KIND_HEARTBEAT:
        fprintf(f, "hb %x %lx %x %x\n", fr->seq, (unsigned long)fr->device_time_us,
                fr->payload.heartbeat.status, fr->payload.heartbeat.rx_dropped);
        break;
    default:
        fprintf(f, "error kind_%u\n", fr->kind);
        break;
    }
}

/* Parses a message line into *fr; returns 0, or -1 if malformed. */
static int parse_message(const char *line, bbr_frame *fr)
{
    char kind[8];
    unsigned long v[16];
    int used = 0;
    int n;
    int i;
    const char *s;
    if (sscanf(line, "%7s%n", kind, &used) != 1) {
        return -1;
    }
    s = line + used;
    for (n = 0; n < 16; n++) {
        char *end;
        while (*s == ' ') {
            s++;
        }
        if (!*s || *s == '\n' || *s == '\r') {
            break;
        }
        v[n] = strtoul(s, &end, 16);
        if (end == s || v[n] > 0xFFFFFFFFul) {
            return -1;
        }
        s = end;
    }
    memset(fr, 0, sizeof *fr);
    if (n < 2) {
        return -1;
    }
    fr->seq = (uint16_t)v[0];
    fr->device_time_us = (uint32_t)v[1];
    if (strcmp(kind, "imu") == 0 && n == 10) {
        bbr_imu_sample *p = &fr->payload.imu_sample;
        fr->kind = BBR_KIND_IMU_SAMPLE;
        for (i = 0; i < 3; i++) {
            p->gyro_rad_s[i] = float_of((uint32_t)v[2 + i]);
            p->accel_m_s2[i] = float_of((uint32_t)v[5 + i]);
        }
        p->temperature_c = float_of((uint32_t)v[8]);
        p->averaged = (uint16_t)v[9];
    } else if (strcmp(kind, "cmd") == 0 && n == 7) {
        bbr_motor_command *p = &fr->payload.motor_command;
        fr->kind = BBR_KIND_MOTOR_COMMAND;
        p->mode = (uint8_t)v[2];
        p->enable = (uint8_t)v[3];
        for (i = 0; i < 3; i++) {
            p->setpoint[i] = float_of((uint32_t)v[4 + i]);
        }
    } else if (strcmp(kind, "fb") == 0 && n == 12) {
        bbr_motor_feedback *p = &fr->payload.motor_feedback;
        fr->kind = BBR_KIND_MOTOR_FEEDBACK;
        for (i = 0; i < 3; i++) {
            uint32_t b = (uint32_t)v[2 + i];
            memcpy(&p->encoder_counts[i], &b, sizeof b);
            p->velocity_rad_s[i] = float_of((uint32_t)v[5 + i]);
            p->current_a[i] = float_of((uint32_t)v[8 + i]);
        }
        p->faults = (uint32_t)v[11];
    } else if (strcmp(kind, "hb") == 0 && n == 4) {
        fr->kind = BBR_KIND_HEARTBEAT;
        fr->payload.heartbeat.status = (uint16_t)v[2];
        fr->payload.heartbeat.rx_dropped = (uint16_t)v[3];
    } else {
        return -1;
    }
    return 0;
}

static int run_encode(void)
{
    char line[LINE_MAX_LEN];
    while (fgets(line, sizeof line, stdin)) {
        bbr_frame fr;
        uint8_t wire[BBR_MAX_WIRE_LEN];
        size_t n;
        bbr_status s;
        if (parse_message(line, &fr) != 0) {
            fprintf(stderr, "malformed message line: %s", line);
            return 2;
        }
        s = bbr_encode(&fr, wire, &n);
        if (s != BBR_OK) {
            printf("error %s\n", bbr_status_name(s));
        } else {
            print_hex(stdout, wire, n);
        }
    }
    return 0;
}

static int run_decode(void)
{
    char line[LINE_MAX_LEN];
    uint8_t bytes[LINE_MAX_LEN / 2];
    bbr_decoder d;
    bbr_decoder_init(&d);
    while (fgets(line, sizeof line, stdin)) {
        long n = parse_hex_bytes(line, bytes, sizeof bytes);
        long i;
        if (n < 0) {
            fprintf(stderr, "malformed hex line: %s", line);
            return 2;
        }
        for (i = 0; i < n; i++) {
            bbr_frame fr;
            bbr_status s = bbr_decoder_push(&d, bytes[i], &fr);
            if (s == BBR_OK) {
                print_message(stdout, &fr);
            } else if (s != BBR_NONE) {
                printf("error %s\n", bbr_status_name(s));
            }
        }
        printf("end\n");
    }
    return 0;
}

/* ---- the self-test against docs/protocol.md ---- */

struct vector {
    const char *name;
    const char *message; /* in the message-line format */
    const char *body;
    const char *wire;
};

/* The four test vectors of docs/protocol.md ("Test vectors"). */
static const struct vector VECTORS[] = {
    {"IMU sample",
     /* seq 7, 1 000 000 us, gyro (0.5, -0.25, 0), accel (0, 0, 9.8125), 25.5 C, 4 */
     "imu 7 f4240 3f000000 be800000 0 0 0 411d0000 41cc0000 4",
     "01 01 07 00 40 42 0f 00 00 00 00 3f 00 00 80 be 00 00 00 00 "
     "00 00 00 00 00 00 00 00 00 00 1d 41 00 00 cc 41 04 00 36 69",
     "00 04 01 01 07 04 40 42 0f 01 01 01 02 3f 01 03 80 be 01 01 "
     "01 01 01 01 01 01 01 01 01 01 01 03 1d 41 01 04 cc 41 04 03 36 69 00"},
    {"motor command",
     /* seq 42, 2 000 000 us, torques, all enabled, (0.5, -1, 0.125) N*m */
     "cmd 2a 1e8480 1 7 3f000000 bf800000 3e000000",
     "01 02 2a 00 80 84 1e 00 01 07 00 00 00 3f 00 00 80 bf 00 00 00 3e 36 7a",
     "00 04 01 02 2a 04 80 84 1e 03 01 07 01 01 02 3f 01 03 80 bf 01 01 04 3e 36 7a 00"},
    {"motor feedback",
     /* seq 43, 2 000 500 us, counts (1000, -1, 0), velocities (1.5, -2, 0),
      * currents (0.75, 0, -0.5), faults 0x100 */
     "fb 2b 1e8674 3e8 ffffffff 0 3fc00000 c0000000 0 3f400000 0 bf000000 100",
     "01 03 2b 00 74 86 1e 00 e8 03 00 00 ff ff ff ff 00 00 00 00 "
     "00 00 c0 3f 00 00 00 c0 00 00 00 00 00 00 40 3f 00 00 00 00 "
     "00 00 00 bf 00 01 00 00 a1 a9",
     "00 04 01 03 2b 04 74 86 1e 03 e8 03 01 05 ff ff ff ff 01 01 "
     "01 01 01 03 c0 3f 01 01 02 c0 01 01 01 01 01 03 40 3f 01 01 "
     "01 01 01 01 02 bf 02 01 01 03 a1 a9 00"},
    {"heartbeat",
     /* seq 65535, 4 294 967 295 us, status 0, 3 dropped */
     "hb ffff ffffffff 0 3",
     "01 04 ff ff ff ff ff ff 00 00 03 00 8f 5d",
     "00 09 01 04 ff ff ff ff ff ff 01 02 03 03 8f 5d 00"},
};
#define VECTOR_COUNT (sizeof VECTORS / sizeof VECTORS[0])

static int same_bytes(const uint8_t *a, size_t na, const uint8_t *b, size_t nb)
{
    return na == nb && memcmp(a, b, na) == 0;
}

/* Encodes a body as it goes on the wire, after changing byte at to value
 * and recomputing the CRC (or not, with fix_crc 0). */
static size_t tampered(const char *body_hex, size_t at, uint8_t value, int fix_crc,
                       uint8_t *wire)
{
    uint8_t body[BBR_MAX_BODY_LEN];
    long n = parse_hex_bytes(body_hex, body, sizeof body);
    size_t m = 0;
    body[at] = value;
    if (fix_crc) {
        uint16_t crc = bbr_crc16(body, (size_t)n - 2);
        body[n - 2] = (uint8_t)(crc & 0xFFu);
        body[n - 1] = (uint8_t)(crc >> 8);
    }
    wire[0] = 0;
    (void)bbr_cobs_encode(body, (size_t)n, wire + 1, BBR_MAX_WIRE_LEN, &m);
    wire[1 + m] = 0;
    return m + 2;
}

/* Feeds bytes to a fresh decoder; returns the status at the first frame. */
static bbr_status decode_one(const uint8_t *b, size_t n, bbr_frame *out)
{
    bbr_decoder d;
    size_t i;
    bbr_decoder_init(&d);
    for (i = 0; i < n; i++) {
        bbr_status s = bbr_decoder_push(&d, b[i], out);
        if (s != BBR_NONE) {
            return s;
        }
    }
    return BBR_NONE;
}

static int run_vectors(void)
{
    size_t v;
    uint8_t stream[4 * BBR_MAX_WIRE_LEN];
    size_t stream_len = 0;
    static const uint8_t check_string[] = "123456789";

    check(bbr_crc16(check_string, 9) == 0x29B1u, "CRC check value 0x29B1");
    check(bbr_crc16_update(bbr_crc16(check_string, 4), check_string + 4, 5) == 0x29B1u,
          "CRC in pieces");

    { /* COBS examples of Cheshire & Baker / Wikipedia. */
        static const char *cases[][2] = {
            {"00", "01 01"},
            {"00 00", "01 01 01"},
            {"11 22 00 33", "03 11 22 02 33"},
            {"11 22 33 44", "05 11 22 33 44"},
            {"11 00 00 00", "02 11 01 01 01"},
        };
        size_t i;
        for (i = 0; i < sizeof cases / sizeof cases[0]; i++) {
            uint8_t raw[8], enc[8], got[16];
            long nr = parse_hex_bytes(cases[i][0], raw, sizeof raw);
            long ne = parse_hex_bytes(cases[i][1], enc, sizeof enc);
            size_t n = 0;
            check(bbr_cobs_encode(raw, (size_t)nr, got, sizeof got, &n) == BBR_OK &&
                      same_bytes(got, n, enc, (size_t)ne),
                  "COBS example encodes");
            check(bbr_cobs_decode(enc, (size_t)ne, got, sizeof got, &n) == BBR_OK &&
                      same_bytes(got, n, raw, (size_t)nr),
                  "COBS example decodes");
        }
    }

    for (v = 0; v < VECTOR_COUNT; v++) {
        const struct vector *t = &VECTORS[v];
        bbr_frame fr, back;
        uint8_t body[BBR_MAX_BODY_LEN], want_body[BBR_MAX_BODY_LEN];
        uint8_t wire[BBR_MAX_WIRE_LEN], want_wire[BBR_MAX_WIRE_LEN];
        long nb = parse_hex_bytes(t->body, want_body, sizeof want_body);
        long nw = parse_hex_bytes(t->wire, want_wire, sizeof want_wire);
        size_t n = 0;
        check(parse_message(t->message, &fr) == 0, t->name);
        check(bbr_encode_body(&fr, body, &n) == BBR_OK && same_bytes(body, n, want_body, (size_t)nb),
              t->name);
        check(n == BBR_HEADER_LEN + bbr_payload_len(fr.kind) + BBR_CRC_LEN, t->name);
        check(bbr_encode(&fr, wire, &n) == BBR_OK && same_bytes(wire, n, want_wire, (size_t)nw),
              t->name);
        check(bbr_decode_body(want_body, (size_t)nb, &back) == BBR_OK &&
                  memcmp(&back, &fr, sizeof fr) == 0,
              t->name);
        check(decode_one(want_wire, (size_t)nw, &back) == BBR_OK &&
                  memcmp(&back, &fr, sizeof fr) == 0,
              t->name);
        memcpy(stream + stream_len, want_wire, (size_t)nw);
        stream_len += (size_t)nw;
        if (checks_failed == 0) {
            printf("vector %s: ok\n", t->name);
        }
    }

    { /* All four back to back, byte by byte. */
        bbr_decoder d;
        bbr_frame fr;
        size_t i;
        size_t good = 0;
        bbr_decoder_init(&d);
        for (i = 0; i < stream_len; i++) {
            bbr_status s = bbr_decoder_push(&d, stream[i], &fr);
            if (s == BBR_OK) {
                bbr_frame want;
                check(good < VECTOR_COUNT && parse_message(VECTORS[good].message, &want) == 0 &&
                          memcmp(&want, &fr, sizeof fr) == 0,
                      "back to back, in order");
                good++;
            } else {
                check(s == BBR_NONE, "back to back, nothing dropped");
            }
        }
        check(good == VECTOR_COUNT && d.stats.frames_ok == VECTOR_COUNT, "back to back, all four");
    }

    { /* Refusals, in the order docs/protocol.md checks them. */
        const char *imu = VECTORS[0].body;
        const char *cmd = VECTORS[1].body;
        uint8_t w[BBR_MAX_WIRE_LEN + 120];
        bbr_frame fr;
        size_t n;
        static const uint8_t short_frame[] = {0, 0x03, 1, 2, 0};
        static const uint8_t broken_cobs[] = {0, 0x09, 1, 2, 0};
        bbr_decoder d;
        size_t i;

        n = tampered(imu, 12, 0x3f ^ 0x10, 0, w);
        check(decode_one(w, n, &fr) == BBR_ERR_CRC, "flipped bit: CRC");
        n = tampered(imu, 0, 2, 1, w);
        check(decode_one(w, n, &fr) == BBR_ERR_VERSION, "version 2");
        n = tampered(imu, 1, 0x09, 1, w);
        check(decode_one(w, n, &fr) == BBR_ERR_UNKNOWN_KIND, "kind 0x09");
        n = tampered(imu, 1, 0x04, 1, w);
        check(decode_one(w, n, &fr) == BBR_ERR_LENGTH, "heartbeat of 40 bytes");
        n = tampered(cmd, 8, 2, 1, w);
        check(decode_one(w, n, &fr) == BBR_ERR_FIELD, "mode 2");
        n = tampered(cmd, 9, 0x0F, 1, w);
        check(decode_one(w, n, &fr) == BBR_ERR_FIELD, "enable 0x0f");
        check(decode_one(short_frame, sizeof short_frame, &fr) == BBR_ERR_TOO_SHORT, "too short");
        check(decode_one(broken_cobs, sizeof broken_cobs, &fr) == BBR_ERR_COBS, "broken COBS");
        w[0] = 0;
        memset(w + 1, 0x55, 100);
        w[101] = 0;
        check(decode_one(w, 102, &fr) == BBR_ERR_TOO_LONG, "100 bytes without delimiter");

        /* After an overflow and garbage, a good frame still decodes. */
        bbr_decoder_init(&d);
        for (i = 0; i < 102; i++) {
            (void)bbr_decoder_push(&d, w[i], &fr);
        }
        (void)bbr_decoder_push(&d, 0x12, &fr);
        (void)bbr_decoder_push(&d, 0x34, &fr);
        n = (size_t)parse_hex_bytes(VECTORS[0].wire, w, sizeof w);
        for (i = 0; i < n; i++) {
            (void)bbr_decoder_push(&d, w[i], &fr);
        }
        /* Dropped: the overflow and the segment 12 34 (its code byte points past it). */
        check(d.stats.frames_ok == 1 && d.stats.framing_errors == 2 && d.stats.crc_errors == 0,
              "resynchronizes after garbage");

        fr.kind = 0x07;
        check(bbr_encode(&fr, w, &n) == BBR_ERR_UNKNOWN_KIND, "encode refuses kind 7");
        parse_message(VECTORS[1].message, &fr);
        fr.payload.motor_command.mode = 2;
        check(bbr_encode(&fr, w, &n) == BBR_ERR_FIELD, "encode refuses mode 2");
        check(bbr_cobs_encode(w, 4, w + 8, 4, &n) == BBR_ERR_BUFFER_TOO_SMALL,
              "COBS output too small");
    }

    printf("vectors: %u checked\nchecks: %d run, %d failed\n", (unsigned)VECTOR_COUNT,
           checks_run, checks_failed);
    return checks_failed == 0 ? 0 : 1;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        return run_vectors();
    }
    if (strcmp(argv[1], "encode") == 0) {
        return run_encode();
    }
    if (strcmp(argv[1], "decode") == 0) {
        return run_decode();
    }
    fprintf(stderr, "usage: %s [encode|decode]\n", argv[0]);
    return 2;
}
