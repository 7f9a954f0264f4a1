/* sha256.h — SHA-256 (FIPS 180-4), written here because the daemon's dependencies
 * (Debian packages, no OpenSSL) offer none with a stable C API.
 *
 * Used for the mesh store's content ids ("sha256:<hex>" of the uploaded bytes) and the
 * response cache keys / ETags. Checked in tests/http against Python's hashlib over bodies
 * of lengths that hit every padding case (55, 56, 63, 64, 65 bytes, ...), streamed in
 * several chunks.
 *
 * Does: hash bytes incrementally. Does NOT: allocate, or do anything cryptographic beyond
 * the digest (no HMAC, no constant-time claims).
 */
#ifndef PS_SHA256_H
#define PS_SHA256_H

#include <stddef.h>
#include <stdint.h>

typedef struct sha256_ctx {
    uint32_t state[8];
    uint64_t bytes;        /* total bytes hashed so far */
    uint8_t block[64];     /* pending partial block */
    size_t fill;           /* bytes used in block */
} sha256_ctx;

void sha256_init(sha256_ctx *c);
void sha256_update(sha256_ctx *c, const void *data, size_t len);
/* Writes the 32-byte digest; c must be re-initialised before reuse. */
void sha256_final(sha256_ctx *c, uint8_t digest[32]);

/* One-shot: writes 64 lowercase hex digits and a NUL into hex (65 bytes). */
void sha256_hex(const void *data, size_t len, char hex[65]);
/* Formats a digest as 64 lowercase hex digits and a NUL. */
void sha256_to_hex(const uint8_t digest[32], char hex[65]);

#endif
