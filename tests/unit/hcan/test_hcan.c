/*
 * test_hcan - channel strings, derivation and the udp_multicast codec.
 * Expected datagrams are python-can 4.6.1's pack_message output (hex below),
 * so a byte drift from python-can fails here. No sockets are opened for
 * udp_multicast (ctest runs outside the test netns).
 */
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hcan.h"

static int failures;

#define CHECK(cond)                                                     \
    do {                                                                \
        if (!(cond)) {                                                  \
            fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
            failures++;                                                 \
        }                                                               \
    } while (0)

static size_t unhex(const char *hex, char *out, size_t cap)
{
    size_t n = 0;
    for (; hex[0] && hex[1] && n < cap; hex += 2) {
        unsigned int b;
        sscanf(hex, "%2x", &b);
        out[n++] = (char)b;
    }
    return n;
}

typedef struct vec {
    hal_can_frame_t f;
    const char *hex; /* python-can pack_message(Message(timestamp=0.0, ...)) */
} vec_t;

static const vec_t vectors[] = {
    {{0x123, 8, {0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88}},
     "8ba974696d657374616d70cb0000000000000000ae6172626974726174696f6e5f6964cd0123ae69735f65787465"
     "6e6465645f6964c2af69735f72656d6f74655f6672616d65c2ae69735f6572726f725f6672616d65c2a76368616e"
     "6e656cc0a3646c6308a464617461c4081122334455667788a569735f6664c2ae626974726174655f737769746368"
     "c2b56572726f725f73746174655f696e64696361746f72c2"},
    {{HAL_CAN_EFF_FLAG | 0x18ff50e5, 3, {1, 2, 3}},
     "8ba974696d657374616d70cb0000000000000000ae6172626974726174696f6e5f6964ce18ff50e5ae69735f6578"
     "74656e6465645f6964c3af69735f72656d6f74655f6672616d65c2ae69735f6572726f725f6672616d65c2a76368"
     "616e6e656cc0a3646c6303a464617461c403010203a569735f6664c2ae626974726174655f737769746368c2b565"
     "72726f725f73746174655f696e64696361746f72c2"},
    {{HAL_CAN_RTR_FLAG | 0x7ff, 4, {0}},
     "8ba974696d657374616d70cb0000000000000000ae6172626974726174696f6e5f6964cd07ffae69735f65787465"
     "6e6465645f6964c2af69735f72656d6f74655f6672616d65c3ae69735f6572726f725f6672616d65c2a76368616e"
     "6e656cc0a3646c6304a464617461c400a569735f6664c2ae626974726174655f737769746368c2b56572726f725f"
     "73746174655f696e64696361746f72c2"},
    {{0x0, 0, {0}},
     "8ba974696d657374616d70cb0000000000000000ae6172626974726174696f6e5f696400ae69735f657874656e64"
     "65645f6964c2af69735f72656d6f74655f6672616d65c2ae69735f6572726f725f6672616d65c2a76368616e6e65"
     "6cc0a3646c6300a464617461c400a569735f6664c2ae626974726174655f737769746368c2b56572726f725f7374"
     "6174655f696e64696361746f72c2"},
    {{HAL_CAN_ERR_FLAG | 0x20, 8, {0}},
     "8ba974696d657374616d70cb0000000000000000ae6172626974726174696f6e5f696420ae69735f657874656e64"
     "65645f6964c2af69735f72656d6f74655f6672616d65c2ae69735f6572726f725f6672616d65c3a76368616e6e65"
     "6cc0a3646c6308a464617461c4080000000000000000a569735f6664c2ae626974726174655f737769746368c2b5"
     "6572726f725f73746174655f696e64696361746f72c2"},
};

static void test_codec_vectors(void)
{
    for (size_t i = 0; i < sizeof vectors / sizeof vectors[0]; i++) {
        char want[256], got[256];
        size_t n = unhex(vectors[i].hex, want, sizeof want);
        int len = hcan_encode(&vectors[i].f, got, sizeof got);
        CHECK(len == (int)n);
        CHECK(len > 0 && memcmp(got, want, n) == 0);
        hal_can_frame_t d;
        CHECK(hcan_decode_datagram(want, n, &d) == 0);
        CHECK(d.id == vectors[i].f.id && d.dlc == vectors[i].f.dlc);
        CHECK(memcmp(d.data, vectors[i].f.data, 8) == 0);
    }
}

static void test_codec_roundtrip(void)
{
    for (int k = 0; k < 4 * 9; k++) {
        hal_can_frame_t f = {0}, d;
        int ext = k & 1, rtr = (k >> 1) & 1;
        f.id = (ext ? HAL_CAN_EFF_FLAG | (0x1ABCDE00u + (uint32_t)k) : 0x700u + (uint32_t)k) |
               (rtr ? HAL_CAN_RTR_FLAG : 0u);
        f.dlc = (uint8_t)(k % 9);
        for (int j = 0; j < f.dlc && !rtr; j++) {
            f.data[j] = (uint8_t)(0xA0 + k + j);
        }
        char buf[256];
        int len = hcan_encode(&f, buf, sizeof buf);
        CHECK(len > 0);
        CHECK(hcan_decode_datagram(buf, (size_t)len, &d) == 0);
        CHECK(d.id == f.id && d.dlc == f.dlc && memcmp(d.data, f.data, 8) == 0);
        /* Any truncation is invalid, never a frame. */
        for (int cut = 0; cut < len; cut++) {
            CHECK(hcan_decode_datagram(buf, (size_t)cut, &d) == -EBADMSG);
        }
    }
    hal_can_frame_t bad = {0x800, 1, {0}};
    char buf[256];
    CHECK(hcan_encode(&bad, buf, 8) == -ENOBUFS); /* cap too small */
    bad.dlc = 9;
    CHECK(hcan_encode(&bad, buf, sizeof buf) == -EINVAL);
}

static void test_codec_rejects(void)
{
    hal_can_frame_t d;
    char buf[256];
    /* The smallest map python-can accepts (ecosystem.md): id 0x123, std, 01 02. */
    size_t n = unhex("83ae6172626974726174696f6e5f6964cd0123ae69735f657874656e6465645f6964c2a4"
                     "64617461c4020102", buf, sizeof buf);
    CHECK(hcan_decode_datagram(buf, n, &d) == 0 && d.id == 0x123 && d.dlc == 2 && d.data[1] == 2);
    /* Missing is_extended_id defaults to extended (python-can's default). */
    n = unhex("82ae6172626974726174696f6e5f6964cd0123a464617461c40101", buf, sizeof buf);
    CHECK(hcan_decode_datagram(buf, n, &d) == 0 && d.id == (HAL_CAN_EFF_FLAG | 0x123));
    const char *bad[] = {
        "",                                    /* empty */
        "c0",                                  /* nil, not a map */
        "81a3666f6f01",                        /* unknown key "foo" */
        "81ae6172626974726174696f6e5f6964a3616263",    /* id as a string */
        "82ae6172626974726174696f6e5f6964cd0123a464617461a3616263", /* data as str */
        /* standard id 0x800 */
        "82ae6172626974726174696f6e5f6964cd0800ae69735f657874656e6465645f6964c2",
        /* dlc 3 with 1 data byte */
        "83ae6172626974726174696f6e5f696401a3646c6303a464617461c40101",
        /* 9 data bytes */
        "82ae6172626974726174696f6e5f696401a464617461c409000102030405060708",
        /* is_fd true */
        "82ae6172626974726174696f6e5f696401a569735f6664c3",
        /* trailing byte after the map */
        "81ae6172626974726174696f6e5f69640100",
        /* a key that is an int */
        "810101",
        /* allocation bombs: containers claiming more elements than bytes */
        "ddffffffff",
        "dfffffffff",
        "81a464617461ddffffffff",
        "81a464617461c6ffffffff00",
        "81a464617461dc0010",
        /* a lone reserved byte; nested maps past the bytes */
        "c1",
        "8f8f8f8f",
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        n = unhex(bad[i], buf, sizeof buf);
        int r = hcan_decode_datagram(buf, n, &d);
        if (r != -EBADMSG) {
            fprintf(stderr, "accepted bad datagram %zu\n", i);
        }
        CHECK(r == -EBADMSG);
    }
    /* Random bytes: never a crash; a frame only if it really is one. */
    uint64_t s = 88172645463325252ull;
    for (int i = 0; i < 20000; i++) {
        size_t len = (size_t)(i % 200);
        for (size_t j = 0; j < len; j++) {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            buf[j] = (char)s;
        }
        if (len > 0 && i % 3 == 0) {
            buf[0] = (char)0x8b; /* start like a map to get deeper into the walker */
        }
        (void)hcan_decode_datagram(buf, len, &d);
    }
    /* Mutations of a valid datagram: whatever decodes is a sane classic frame. */
    char base[256];
    size_t bn = unhex(vectors[1].hex, base, sizeof base);
    for (int i = 0; i < 50000; i++) {
        memcpy(buf, base, bn);
        for (int m = 0; m < 1 + i % 3; m++) {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            buf[(s >> 8) % bn] = (char)s;
        }
        if (hcan_decode_datagram(buf, bn - (size_t)(i % 2), &d) == 0) {
            CHECK(d.dlc <= 8);
            CHECK((d.id & HAL_CAN_EFF_FLAG) ? (d.id & 0x1FFFFFFFu) == (d.id & ~0xE0000000u)
                                            : (d.id & ~0xE0000000u) <= 0x7FF);
        }
    }
}

static void expect_open_error(const char *ch, int err, const char *needle)
{
    hcan_t *b = (hcan_t *)1;
    const char *msg = NULL;
    int r = hcan_open(&b, ch, &msg);
    CHECK(r == err);
    CHECK(b == NULL);
    CHECK(msg != NULL && strstr(msg, needle) != NULL && strchr(msg, '\n') == NULL);
    if (msg && !strstr(msg, needle)) {
        fprintf(stderr, "  for '%s': got '%s', want '%s'\n", ch, msg, needle);
    }
}

static void test_parser(void)
{
    expect_open_error("", -EINVAL, "empty channel");
    expect_open_error("vcan0", -EINVAL, "malformed channel string 'vcan0'");
    expect_open_error("pcan:PCAN_USBBUS1", -EINVAL, "unknown interface");
    expect_open_error("socketcan:", -EINVAL, "missing interface name");
    expect_open_error("udp_multicast:", -EINVAL, "missing multicast group");
    expect_open_error("udp_multicast:?port=43113", -EINVAL, "missing multicast group");
    expect_open_error("udp_multicast:239.74.163.2?port=", -EINVAL, "bad port");
    expect_open_error("udp_multicast:239.74.163.2?port=70000", -EINVAL, "bad port");
    expect_open_error("udp_multicast:239.74.163.2?port=12ab", -EINVAL, "bad port");
    expect_open_error("udp_multicast:239.74.163.2?ttl=3", -EINVAL, "only ?port=N");
    expect_open_error("udp_multicast:10.1.2.3", -EINVAL, "not a multicast group");
    expect_open_error("udp_multicast:eth0", -EINVAL, "not an IPv4 address");
    expect_open_error("udp_multicast:ff15::1", -EAFNOSUPPORT, "IPv6");
    expect_open_error("socketcan:vcan0?port=1", -EINVAL, "socketcan takes no options");
    expect_open_error("socketcan:averyveryverylongname0", -ENAMETOOLONG, "too long");
}

static void expect_derive(const char *base, int k, const char *want)
{
    char out[128];
    int r = hcan_derive_channel(base, k, out, sizeof out);
    CHECK(want ? r == 0 && strcmp(out, want) == 0 : r < 0);
    if (want && r == 0 && strcmp(out, want)) {
        fprintf(stderr, "  derive(%s, %d) = %s, want %s\n", base, k, out, want);
    }
}

static void test_derive(void)
{
    expect_derive("udp_multicast:239.74.163.2", 0, "udp_multicast:239.74.163.2?port=43113");
    expect_derive("udp_multicast:239.74.163.2", 3, "udp_multicast:239.74.163.2?port=43116");
    expect_derive("udp_multicast:239.74.163.2?port=43177", 5, "udp_multicast:239.74.163.2?port=43182");
    expect_derive("udp_multicast:239.74.163.2?port=65535", 1, NULL);
    expect_derive("socketcan:vcan0", 0, "socketcan:vcan0");
    expect_derive("socketcan:vcan8", 7, "socketcan:vcan15");
    expect_derive("socketcan:can0", 3, "socketcan:can3");
    expect_derive("socketcan:vcan", 1, NULL);
    expect_derive("socketcan:vcan0", -1, NULL);
    expect_derive("bogus:x", 1, NULL);
    char tiny[8];
    CHECK(hcan_derive_channel("socketcan:vcan0", 1, tiny, sizeof tiny) == -ENAMETOOLONG);
}

int main(void)
{
    test_codec_vectors();
    test_codec_roundtrip();
    test_codec_rejects();
    test_parser();
    test_derive();
    if (failures) {
        fprintf(stderr, "test_hcan: %d failure(s)\n", failures);
        return 1;
    }
    printf("test_hcan: ok\n");
    return 0;
}
