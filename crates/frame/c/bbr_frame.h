/*
 * bbr_frame: the wire frames of the ball-balancing robot's IMU board and
 * motor board, in portable C99, for the boards' firmware (Arduino, STM32,
 * RP2040, ...). The twin of the Rust crate bbr-frame (crates/frame), checked
 * against it byte for byte by crates/frame/tests/c_implementation.rs.
 * docs/protocol.md is the reference, with test vectors.
 *
 * Every frame goes on the wire as 0x00, COBS(body), 0x00; the body is
 * version (1), kind, sequence number (u16), device time (u32, us), the
 * kind's payload, and CRC-16/CCITT-FALSE of all that (u16); everything
 * little-endian, physical values IEEE 754 binary32 in SI units.
 *
 * No allocation, no global state, no libc but memcpy and memset; the byte
 * order and float layout of the target do not matter (fields are written
 * byte by byte; floats must be IEEE 754 binary32, checked at compile time
 * by size). Not thread-safe per decoder (one bbr_decoder per receiver).
 */
#ifndef BBR_FRAME_H
#define BBR_FRAME_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The protocol version; a frame of another is refused. */
#define BBR_PROTOCOL_VERSION 1u
/* Bytes of the header (version, kind, sequence, device time). */
#define BBR_HEADER_LEN 8u
/* Bytes of the CRC. */
#define BBR_CRC_LEN 2u
/* Payload sizes by kind, bytes. */
#define BBR_IMU_SAMPLE_LEN 30u
#define BBR_MOTOR_COMMAND_LEN 14u
#define BBR_MOTOR_FEEDBACK_LEN 40u
#define BBR_HEARTBEAT_LEN 4u
/* The largest body (motor feedback): header, payload, CRC. */
#define BBR_MAX_BODY_LEN (BBR_HEADER_LEN + BBR_MOTOR_FEEDBACK_LEN + BBR_CRC_LEN)
/* The largest COBS-encoded body (without delimiters). */
#define BBR_MAX_ENCODED_LEN (BBR_MAX_BODY_LEN + BBR_MAX_BODY_LEN / 254u + 1u)
/* The largest frame on the wire: 0x00, the encoded body, 0x00. */
#define BBR_MAX_WIRE_LEN (BBR_MAX_ENCODED_LEN + 2u)
/* The frame delimiter. */
#define BBR_DELIMITER 0x00u

/* The largest COBS encoding of n bytes (without delimiter). */
#define BBR_COBS_MAX_ENCODED_LEN(n) ((n) + (n) / 254u + 1u)

/* Frame kinds, the body's byte 1. */
enum bbr_kind {
    BBR_KIND_IMU_SAMPLE = 0x01,
    BBR_KIND_MOTOR_COMMAND = 0x02,
    BBR_KIND_MOTOR_FEEDBACK = 0x03,
    BBR_KIND_HEARTBEAT = 0x04
};

/* Motor command modes. */
enum bbr_command_mode {
    BBR_MODE_CURRENT = 0, /* setpoints in A */
    BBR_MODE_TORQUE = 1   /* setpoints in N*m */
};

/* The bits of bbr_motor_command.enable that mean something. */
#define BBR_ENABLE_MASK 0x07u

/* Fault bits of motor i + 1 in bbr_motor_feedback.faults: shift by 8 * i. */
#define BBR_MOTOR_FAULT_OVERCURRENT 0x01u
#define BBR_MOTOR_FAULT_OVERTEMPERATURE 0x02u
#define BBR_MOTOR_FAULT_ENCODER 0x04u
#define BBR_MOTOR_FAULT_DRIVER 0x08u
/* Fault bits of the board (bits 24..31). */
#define BBR_BOARD_FAULT_UNDERVOLTAGE (UINT32_C(1) << 24)
#define BBR_BOARD_FAULT_OVERVOLTAGE (UINT32_C(1) << 25)
#define BBR_BOARD_FAULT_WATCHDOG (UINT32_C(1) << 26)

/* Results. BBR_OK is 0; the refusals of a received frame come in the order
 * docs/protocol.md checks them. */
typedef enum bbr_status {
    BBR_OK = 0,
    BBR_NONE,                  /* decoder: no frame ended at this byte */
    BBR_ERR_BUFFER_TOO_SMALL,  /* an output buffer is too small */
    BBR_ERR_COBS,              /* COBS broken (0x00 inside, code past the end) */
    BBR_ERR_TOO_LONG,          /* more than the largest frame */
    BBR_ERR_TOO_SHORT,         /* shorter than header and CRC */
    BBR_ERR_CRC,               /* CRC mismatch */
    BBR_ERR_VERSION,           /* byte 0 is not BBR_PROTOCOL_VERSION */
    BBR_ERR_UNKNOWN_KIND,      /* byte 1 is not a kind */
    BBR_ERR_LENGTH,            /* the length is not the kind's */
    BBR_ERR_FIELD              /* a forbidden field value (command mode, enable) */
} bbr_status;

/* 0x01, IMU board -> host. */
typedef struct bbr_imu_sample {
    float gyro_rad_s[3];   /* angular rate about the IMU's x, y, z */
    float accel_m_s2[3];   /* specific force along the IMU's x, y, z */
    float temperature_c;
    uint16_t averaged;     /* raw samples averaged into this one */
} bbr_imu_sample;

/* 0x02, host -> motor board. */
typedef struct bbr_motor_command {
    uint8_t mode;          /* enum bbr_command_mode */
    uint8_t enable;        /* bit i enables motor i + 1 (BBR_ENABLE_MASK) */
    float setpoint[3];     /* A or N*m by mode */
} bbr_motor_command;

/* 0x03, motor board -> host. */
typedef struct bbr_motor_feedback {
    int32_t encoder_counts[3];  /* wrapping */
    float velocity_rad_s[3];    /* wheel angular velocities */
    float current_a[3];         /* measured motor currents */
    uint32_t faults;            /* 0 = none; see the fault bits above */
} bbr_motor_feedback;

/* 0x04, either way. */
typedef struct bbr_heartbeat {
    uint16_t status;       /* 0 = nominal */
    uint16_t rx_dropped;   /* frames the sender dropped on receive, wrapping */
} bbr_heartbeat;

/* One frame: header fields and the payload of its kind. */
typedef struct bbr_frame {
    uint8_t kind;              /* enum bbr_kind, selects the union member */
    uint16_t seq;              /* the sender's sequence number, wrapping */
    uint32_t device_time_us;   /* the sender's clock, wrapping */
    union {
        bbr_imu_sample imu_sample;
        bbr_motor_command motor_command;
        bbr_motor_feedback motor_feedback;
        bbr_heartbeat heartbeat;
    } payload;
} bbr_frame;

/* CRC-16/CCITT-FALSE of data (check value of "123456789": 0x29B1). */
uint16_t bbr_crc16(const uint8_t *data, size_t len);
/* Continues a CRC from crc (start with 0xFFFF) over data. */
uint16_t bbr_crc16_update(uint16_t crc, const uint8_t *data, size_t len);

/* COBS-encodes src into dst (no delimiter); *out_len gets the length.
 * BBR_ERR_BUFFER_TOO_SMALL if cap < BBR_COBS_MAX_ENCODED_LEN(len). */
bbr_status bbr_cobs_encode(const uint8_t *src, size_t len, uint8_t *dst, size_t cap,
                           size_t *out_len);
/* Decodes one COBS block src (no delimiter) into dst; *out_len gets the
 * length. BBR_ERR_COBS if broken, BBR_ERR_TOO_LONG if it exceeds cap. */
bbr_status bbr_cobs_decode(const uint8_t *src, size_t len, uint8_t *dst, size_t cap,
                           size_t *out_len);

/* The payload size of a kind, or 0 if kind is not one. */
size_t bbr_payload_len(uint8_t kind);

/* Writes the body (header, payload, CRC) of f; *out_len gets its length.
 * BBR_ERR_UNKNOWN_KIND for a bad kind, BBR_ERR_FIELD for a command mode
 * other than 0 or 1; enable bits 3..7 are cleared, as the Rust encoder does. */
bbr_status bbr_encode_body(const bbr_frame *f, uint8_t out[BBR_MAX_BODY_LEN], size_t *out_len);
/* Writes f as it goes on the wire: 0x00, COBS(body), 0x00. */
bbr_status bbr_encode(const bbr_frame *f, uint8_t out[BBR_MAX_WIRE_LEN], size_t *out_len);
/* Decodes a body (COBS undone): checks length, CRC, version, kind, length
 * for the kind and fields, in that order. */
bbr_status bbr_decode_body(const uint8_t *body, size_t len, bbr_frame *out);

/* Counters of a decoder since bbr_decoder_init. */
typedef struct bbr_decode_stats {
    uint32_t frames_ok;
    uint32_t crc_errors;
    uint32_t framing_errors;  /* COBS, too long, too short, wrong length */
    uint32_t version_errors;
    uint32_t content_errors;  /* unknown kind, forbidden field */
} bbr_decode_stats;

/* A streaming decoder: bytes in, checked frames out, resynchronizing at
 * the next 0x00 after anything broken. Empty frames (two delimiters in a
 * row) are skipped. Treat the members as private. */
typedef struct bbr_decoder {
    uint8_t buf[BBR_MAX_ENCODED_LEN];
    size_t len;
    size_t overflow;
    bbr_decode_stats stats;
} bbr_decoder;

void bbr_decoder_init(bbr_decoder *d);
/* Forgets a partial frame (the counters stay). */
void bbr_decoder_reset(bbr_decoder *d);
/* Takes one byte. BBR_NONE: nothing ended here; BBR_OK: *out holds a good
 * frame; otherwise why the frame that ended here was dropped (counted). */
bbr_status bbr_decoder_push(bbr_decoder *d, uint8_t byte, bbr_frame *out);

/* A short name of a status, for logs. */
const char *bbr_status_name(bbr_status s);

#ifdef __cplusplus
}
#endif

#endif /* BBR_FRAME_H */
