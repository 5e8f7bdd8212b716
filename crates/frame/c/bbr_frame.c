/*
 * bbr_frame: see bbr_frame.h. Portable C99, no allocation, no libc but
 * memcpy and memset. Follows crates/frame/src (cobs.rs, crc.rs, frame.rs,
 * decoder.rs) step for step.
 */
#include "bbr_frame.h"

#include <string.h>

/* A float must be IEEE 754 binary32 (its bits are sent as a u32). */
typedef char bbr_float_is_32_bits[(sizeof(float) == 4u) ? 1 : -1];

/* ---- CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection ---- */

uint16_t bbr_crc16_update(uint16_t crc, const uint8_t *data, size_t len)
{
    size_t i;
    for (i = 0; i < len; i++) {
        int bit;
        crc = (uint16_t)(crc ^ (uint16_t)((uint16_t)data[i] << 8));
        for (bit = 0; bit < 8; bit++) {
            if (crc & 0x8000u) {
                crc = (uint16_t)((uint16_t)(crc << 1) ^ 0x1021u);
            } else {
                crc = (uint16_t)(crc << 1);
            }
        }
    }
    return crc;
}

uint16_t bbr_crc16(const uint8_t *data, size_t len)
{
    return bbr_crc16_update(0xFFFFu, data, len);
}

/* ---- COBS ---- */

bbr_status bbr_cobs_encode(const uint8_t *src, size_t len, uint8_t *dst, size_t cap,
                           size_t *out_len)
{
    size_t code_at = 0;
    size_t out = 1;
    uint8_t code = 1;
    size_t i;
    if (cap < BBR_COBS_MAX_ENCODED_LEN(len)) {
        return BBR_ERR_BUFFER_TOO_SMALL;
    }
    for (i = 0; i < len; i++) {
        if (src[i] == BBR_DELIMITER) {
            dst[code_at] = code;
            code_at = out++;
            code = 1;
        } else {
            dst[out++] = src[i];
            code++;
            if (code == 0xFFu) {
                dst[code_at] = code;
                code_at = out++;
                code = 1;
            }
        }
    }
    dst[code_at] = code;
    *out_len = out;
    return BBR_OK;
}

bbr_status bbr_cobs_decode(const uint8_t *src, size_t len, uint8_t *dst, size_t cap,
                           size_t *out_len)
{
    size_t at = 0;
    size_t out = 0;
    while (at < len) {
        uint8_t code = src[at];
        size_t start = at + 1;
        size_t end;
        size_t i;
        if (code == BBR_DELIMITER) {
            return BBR_ERR_COBS;
        }
        end = start + (size_t)code - 1;
        if (end > len) {
            return BBR_ERR_COBS;
        }
        for (i = start; i < end; i++) {
            if (src[i] == BBR_DELIMITER) {
                return BBR_ERR_COBS;
            }
        }
        if (end - start > cap - out) {
            return BBR_ERR_TOO_LONG;
        }
        memcpy(dst + out, src + start, end - start);
        out += end - start;
        at = end;
        if (code != 0xFFu && at < len) {
            if (out >= cap) {
                return BBR_ERR_TOO_LONG;
            }
            dst[out++] = 0;
        }
    }
    *out_len = out;
    return BBR_OK;
}

/* ---- little-endian fields ---- */

static void put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)((v >> 8) & 0xFFu);
    p[2] = (uint8_t)((v >> 16) & 0xFFu);
    p[3] = (uint8_t)(v >> 24);
}

static void put_f32(uint8_t *p, const float *v)
{
    uint32_t bits;
    memcpy(&bits, v, sizeof bits);
    put_u32(p, bits);
}

static void put_f32x3(uint8_t *p, const float v[3])
{
    put_f32(p, &v[0]);
    put_f32(p + 4, &v[1]);
    put_f32(p + 8, &v[2]);
}

static uint16_t get_u16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (uint16_t)(p[1] << 8));
}

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) |
           ((uint32_t)p[3] << 24);
}

static int32_t get_i32(const uint8_t *p)
{
    uint32_t bits = get_u32(p);
    int32_t v;
    memcpy(&v, &bits, sizeof v); /* two's complement, as the wire */
    return v;
}

static void get_f32(const uint8_t *p, float *v)
{
    uint32_t bits = get_u32(p);
    memcpy(v, &bits, sizeof bits);
}

static void get_f32x3(const uint8_t *p, float v[3])
{
    get_f32(p, &v[0]);
    get_f32(p + 4, &v[1]);
    get_f32(p + 8, &v[2]);
}

/* ---- frames ---- */

size_t bbr_payload_len(uint8_t kind)
{
    switch (kind) {
    case BBR_KIND_IMU_SAMPLE:
        return BBR_IMU_SAMPLE_LEN;
    case BBR_KIND_MOTOR_COMMAND:
        return BBR_MOTOR_COMMAND_LEN;
    case BBR_KIND_MOTOR_FEEDBACK:
        return BBR_MOTOR_FEEDBACK_LEN;
    case BBR_KIND_HEARTBEAT:
        return BBR_HEARTBEAT_LEN;
    default:
        return 0;
    }
}

bbr_status bbr_encode_body(const bbr_frame *f, uint8_t out[BBR_MAX_BODY_LEN], size_t *out_len)
{
    size_t n = bbr_payload_len(f->kind);
    uint8_t *p = out + BBR_HEADER_LEN;
    uint16_t crc;
    int32_t i;
    if (n == 0) {
        return BBR_ERR_UNKNOWN_KIND;
    }
    out[0] = BBR_PROTOCOL_VERSION;
    out[1] = f->kind;
    put_u16(out + 2, f->seq);
    put_u32(out + 4, f->device_time_us);
    switch (f->kind) {
    case BBR_KIND_IMU_SAMPLE: {
        const bbr_imu_sample *s = &f->payload.imu_sample;
        put_f32x3(p, s->gyro_rad_s);
        put_f32x3(p + 12, s->accel_m_s2);
        put_f32(p + 24, &s->temperature_c);
        put_u16(p + 28, s->averaged);
        break;
    }
    case BBR_KIND_MOTOR_COMMAND: {
        const bbr_motor_command *c = &f->payload.motor_command;
        if (c->mode != BBR_MODE_CURRENT && c->mode != BBR_MODE_TORQUE) {
            return BBR_ERR_FIELD;
        }
        p[0] = c->mode;
        p[1] = (uint8_t)(c->enable & BBR_ENABLE_MASK);
        put_f32x3(p + 2, c->setpoint);
        break;
    }
    case BBR_KIND_MOTOR_FEEDBACK: {
        const bbr_motor_feedback *m = &f->payload.motor_feedback;
        for (i = 0; i < 3; i++) {
            uint32_t bits;
            memcpy(&bits, &m->encoder_counts[i], sizeof bits);
            put_u32(p + 4 * i, bits);
        }
        put_f32x3(p + 12, m->velocity_rad_s);
        put_f32x3(p + 24, m->current_a);
        put_u32(p + 36, m->faults);
        break;
    }
    default: { /* BBR_KIND_HEARTBEAT: the only kind left */
        const bbr_heartbeat *h = &f->payload.heartbeat;
        put_u16(p, h->status);
        put_u16(p + 2, h->rx_dropped);
        break;
    }
    }
    crc = bbr_crc16(out, BBR_HEADER_LEN + n);
    put_u16(out + BBR_HEADER_LEN + n, crc);
    *out_len = BBR_HEADER_LEN + n + BBR_CRC_LEN;
    return BBR_OK;
}

bbr_status bbr_encode(const bbr_frame *f, uint8_t out[BBR_MAX_WIRE_LEN], size_t *out_len)
{
    uint8_t body[BBR_MAX_BODY_LEN];
    size_t n;
    size_t m;
    bbr_status s = bbr_encode_body(f, body, &n);
    if (s != BBR_OK) {
        return s;
    }
    out[0] = BBR_DELIMITER;
    s = bbr_cobs_encode(body, n, out + 1, BBR_MAX_WIRE_LEN - 2u, &m);
    if (s != BBR_OK) {
        return s;
    }
    out[1 + m] = BBR_DELIMITER;
    *out_len = m + 2;
    return BBR_OK;
}

bbr_status bbr_decode_body(const uint8_t *body, size_t len, bbr_frame *out)
{
    const uint8_t *p = body + BBR_HEADER_LEN;
    size_t n;
    int32_t i;
    if (len < BBR_HEADER_LEN + BBR_CRC_LEN) {
        return BBR_ERR_TOO_SHORT;
    }
    if (len > BBR_MAX_BODY_LEN) {
        return BBR_ERR_TOO_LONG;
    }
    if (get_u16(body + len - BBR_CRC_LEN) != bbr_crc16(body, len - BBR_CRC_LEN)) {
        return BBR_ERR_CRC;
    }
    if (body[0] != BBR_PROTOCOL_VERSION) {
        return BBR_ERR_VERSION;
    }
    n = bbr_payload_len(body[1]);
    if (n == 0) {
        return BBR_ERR_UNKNOWN_KIND;
    }
    if (len != BBR_HEADER_LEN + n + BBR_CRC_LEN) {
        return BBR_ERR_LENGTH;
    }
    if (body[1] == BBR_KIND_MOTOR_COMMAND &&
        ((p[0] != BBR_MODE_CURRENT && p[0] != BBR_MODE_TORQUE) || (p[1] & ~BBR_ENABLE_MASK) != 0u)) {
        return BBR_ERR_FIELD;
    }
    memset(out, 0, sizeof *out);
    out->kind = body[1];
    out->seq = get_u16(body + 2);
    out->device_time_us = get_u32(body + 4);
    switch (out->kind) {
    case BBR_KIND_IMU_SAMPLE: {
        bbr_imu_sample *s = &out->payload.imu_sample;
        get_f32x3(p, s->gyro_rad_s);
        get_f32x3(p + 12, s->accel_m_s2);
        get_f32(p + 24, &s->temperature_c);
        s->averaged = get_u16(p + 28);
        break;
    }
    case BBR_KIND_MOTOR_COMMAND: {
        bbr_motor_command *c = &out->payload.motor_command;
        c->mode = p[0];
        c->enable = p[1];
        get_f32x3(p + 2, c->setpoint);
        break;
    }
    case BBR_KIND_MOTOR_FEEDBACK: {
        bbr_motor_feedback *m = &out->payload.motor_feedback;
        for (i = 0; i < 3; i++) {
            m->encoder_counts[i] = get_i32(p + 4 * i);
        }
        get_f32x3(p + 12, m->velocity_rad_s);
        get_f32x3(p + 24, m->current_a);
        m->faults = get_u32(p + 36);
        break;
    }
    default: { /* BBR_KIND_HEARTBEAT */
        bbr_heartbeat *h = &out->payload.heartbeat;
        h->status = get_u16(p);
        h->rx_dropped = get_u16(p + 2);
        break;
    }
    }
    return BBR_OK;
}

/* ---- the streaming decoder ---- */

void bbr_decoder_init(bbr_decoder *d)
{
    memset(d, 0, sizeof *d);
}

void bbr_decoder_reset(bbr_decoder *d)
{
    d->len = 0;
    d->overflow = 0;
}

static bbr_status count(bbr_decode_stats *st, bbr_status s)
{
    switch (s) {
    case BBR_OK:
        st->frames_ok++;
        break;
    case BBR_ERR_CRC:
        st->crc_errors++;
        break;
    case BBR_ERR_VERSION:
        st->version_errors++;
        break;
    case BBR_ERR_UNKNOWN_KIND:
    case BBR_ERR_FIELD:
        st->content_errors++;
        break;
    default:
        st->framing_errors++;
        break;
    }
    return s;
}

bbr_status bbr_decoder_push(bbr_decoder *d, uint8_t byte, bbr_frame *out)
{
    uint8_t body[BBR_MAX_BODY_LEN];
    size_t n;
    size_t len;
    bbr_status s;
    if (byte != BBR_DELIMITER) {
        if (d->overflow > 0) {
            d->overflow++;
        } else if (d->len < sizeof d->buf) {
            d->buf[d->len++] = byte;
        } else {
            d->overflow = d->len + 1;
            d->len = 0;
        }
        return BBR_NONE;
    }
    len = d->len;
    d->len = 0;
    if (d->overflow > 0) {
        d->overflow = 0;
        return count(&d->stats, BBR_ERR_TOO_LONG);
    }
    if (len == 0) {
        return BBR_NONE;
    }
    s = bbr_cobs_decode(d->buf, len, body, sizeof body, &n);
    if (s == BBR_OK) {
        s = bbr_decode_body(body, n, out);
    }
    return count(&d->stats, s);
}

const char *bbr_status_name(bbr_status s)
{
    switch (s) {
    case BBR_OK:
        return "ok";
    case BBR_NONE:
        return "none";
    case BBR_ERR_BUFFER_TOO_SMALL:
        return "buffer_too_small";
    case BBR_ERR_COBS:
        return "cobs";
    case BBR_ERR_TOO_LONG:
        return "too_long";
    case BBR_ERR_TOO_SHORT:
        return "too_short";
    case BBR_ERR_CRC:
        return "crc";
    case BBR_ERR_VERSION:
        return "version";
    case BBR_ERR_UNKNOWN_KIND:
        return "unknown_kind";
    case BBR_ERR_LENGTH:
        return "length";
    case BBR_ERR_FIELD:
        return "field";
    default:
        return "unknown_status";
    }
}
