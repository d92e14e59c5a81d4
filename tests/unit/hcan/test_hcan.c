/*
 * test_hcan - channel strings, derivation and the udp_multicast codec.
 * Expected datagrams are python-can 4.6.1's pack_message output (hex below),
 * so a byte drift from python-can fails here. No sockets are opened for
 * udp_multicast unless run as `test_hcan --sockets` (ctest does that inside
 * tools/in_netns for the batched-port test).
 */
#include <arpa/inet.h>
#include <errno.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "hcan.h"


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
        for (int j = 0; j < f.dlc && j < 8 && !rtr; j++) { /* j < 8: GCC -O3 cannot see dlc <= 8 */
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
    expect_open_error("udp_multicast:239.74.163.2?batch=2", -EINVAL, "batch=0|1");
    expect_open_error("udp_multicast:239.74.163.2?port=43113&batch", -EINVAL, "batch=0|1");
    expect_open_error("udp_multicast:239.74.163.2?port=43113&port=1", -EINVAL, "bad port");
    expect_open_error("socketcan:vcan0?batch=1", -EINVAL, "socketcan takes no options");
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

static hal_can_frame_t mkframe(uint32_t id, uint8_t dlc, uint8_t seed)
{
    hal_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = id;
    f.dlc = dlc;
    for (int i = 0; i < dlc; i++) {
        f.data[i] = (uint8_t)(seed + i);
    }
    return f;
}

static int same(const hal_can_frame_t *a, const hal_can_frame_t *b)
{
    return a->id == b->id && a->dlc == b->dlc && memcmp(a->data, b->data, 8) == 0;
}

/* A batched datagram (python-can maps concatenated) decodes to every frame
 * in order; the first invalid map (or a non-msgpack tail) is counted once
 * and drops the rest of the datagram (bounded decode work per datagram). */
static void test_batch_codec(void)
{
    hal_can_frame_t in[3] = {mkframe(0x101, 5, 1), mkframe(HAL_CAN_EFF_FLAG | 0x9F000001u, 8, 7),
                             mkframe(0x7FF, 0, 0)};
    hal_can_frame_t out[8];
    char buf[2048];
    size_t len = 0;
    for (int i = 0; i < 3; i++) {
        int l = hcan_encode(&in[i], buf + len, sizeof buf - len);
        CHECK(l > 0);
        len += (size_t)l;
    }
    int bad = -1;
    CHECK(hcan_decode_batch(buf, len, out, 8, &bad) == 3 && bad == 0);
    for (int i = 0; i < 3; i++) {
        CHECK(same(&in[i], &out[i]));
    }
    /* a well-formed map that is no frame ({"x": 1}) between two frames */
    size_t l1 = (size_t)hcan_encode(&in[0], buf, sizeof buf);
    memcpy(buf + l1, "\x81\xa1x\x01", 4);
    int l2 = hcan_encode(&in[1], buf + l1 + 4, sizeof buf - l1 - 4);
    /* the first invalid map ends the datagram: the frame after it is dropped too */
    CHECK(hcan_decode_batch(buf, l1 + 4 + (size_t)l2, out, 8, &bad) == 1 && bad == 1);
    CHECK(same(&out[0], &in[0]));
    /* a garbage tail (0xc1 is never msgpack) after one frame */
    memcpy(buf + l1, "\xc1garbage", 8);
    CHECK(hcan_decode_batch(buf, l1 + 8, out, 8, &bad) == 1 && bad == 1 && same(&out[0], &in[0]));
    /* a truncated last map */
    CHECK(hcan_decode_batch(buf, l1 + (size_t)l2 / 2, out, 8, &bad) == 1 && bad == 1);
    /* max bounds the output */
    CHECK(hcan_decode_batch(buf, l1, out, 0, &bad) == 0);
}

/* Sockets (inside tools/in_netns): a batched port delivers the frames of one
 * hcan_send_many in one datagram; buffered frames come before the next
 * datagram; a garbage tail is counted invalid and skipped. */
static void test_batch_sockets(void)
{
    const char *ch = "udp_multicast:239.74.163.9?port=43990&batch=1";
    hcan_t *a = NULL, *b = NULL, *plain = NULL;
    const char *err = NULL;
    CHECK(hcan_open(&a, ch, &err) == 0);
    CHECK(hcan_open(&b, ch, &err) == 0);
    CHECK(hcan_open(&plain, "udp_multicast:239.74.163.9?port=43990", &err) == 0);
    if (!a || !b || !plain) {
        fprintf(stderr, "  cannot open %s: %s\n", ch, err ? err : "?");
        return;
    }
    hal_can_frame_t f[4] = {mkframe(0x001, 8, 1), mkframe(0x101, 5, 2),
                            mkframe(HAL_CAN_EFF_FLAG | 0x9F000002u, 8, 3), mkframe(0x77F, 1, 4)};
    hal_can_frame_t g;
    CHECK(hcan_send_many(a, f, 3) == 3);
    hcan_stats_t st;
    hcan_get_stats(a, &st);
    CHECK(st.tx_frames == 3);
    CHECK(hcan_pending(b) == 0);
    CHECK(hcan_recv(b, &g, 1000000) == 1 && same(&g, &f[0]));
    CHECK(hcan_pending(b) == 1); /* the other two came in the same datagram */
    CHECK(hcan_send(a, &f[3]) == 0);
    CHECK(hcan_recv(b, &g, 1000000) == 1 && same(&g, &f[1]));
    CHECK(hcan_recv(b, &g, 1000000) == 1 && same(&g, &f[2]));
    CHECK(hcan_pending(b) == 0);
    CHECK(hcan_recv(b, &g, 1000000) == 1 && same(&g, &f[3]));
    CHECK(hcan_recv(b, &g, 0) == 0);
    /* an unbatched receiver sees the batched datagram as one invalid datagram
     * and the single frame as a frame */
    CHECK(hcan_recv(plain, &g, 0) == 0 || same(&g, &f[3]));
    hcan_get_stats(plain, &st);
    CHECK(st.rx_invalid == 1);
    /* one frame plus a garbage tail, sent by a plain socket */
    char buf[512];
    int l = hcan_encode(&f[1], buf, sizeof buf);
    memcpy(buf + l, "\xc1garbage", 8);
    int s = socket(AF_INET, SOCK_DGRAM, 0);
    struct sockaddr_in ga = {.sin_family = AF_INET, .sin_port = htons(43990)};
    inet_pton(AF_INET, "239.74.163.9", &ga.sin_addr);
    struct in_addr lo = {htonl(INADDR_LOOPBACK)};
    CHECK(s >= 0 && setsockopt(s, IPPROTO_IP, IP_MULTICAST_IF, &lo, sizeof lo) == 0);
    CHECK(sendto(s, buf, (size_t)l + 8, 0, (struct sockaddr *)&ga, sizeof ga) == l + 8);
    CHECK(sendto(s, buf, (size_t)l, 0, (struct sockaddr *)&ga, sizeof ga) == l);
    close(s);
    hcan_get_stats(b, &st);
    uint64_t inv0 = st.rx_invalid;
    CHECK(hcan_recv(b, &g, 1000000) == 1 && same(&g, &f[1]));
    CHECK(hcan_recv(b, &g, 1000000) == 1 && same(&g, &f[1])); /* the next datagram */
    hcan_get_stats(b, &st);
    CHECK(st.rx_invalid == inv0 + 1);
    hcan_close(a);
    hcan_close(b);
    hcan_close(plain);
}

int main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "--sockets") == 0) {
        test_batch_sockets();
        if (check_failures) {
            fprintf(stderr, "test_hcan --sockets: %d failure(s)\n", check_failures);
            return 1;
        }
        printf("test_hcan --sockets: ok\n");
        return 0;
    }
    test_batch_codec();
    test_codec_vectors();
    test_codec_roundtrip();
    test_codec_rejects();
    test_parser();
    test_derive();
    if (check_failures) {
        fprintf(stderr, "test_hcan: %d failure(s)\n", check_failures);
        return 1;
    }
    printf("test_hcan: ok\n");
    return 0;
}
