/*
 * hcan_udp.c - the udp_multicast transport: a receive socket joined to the
 * group on loopback, a separate connected send socket (its port tells our
 * own looped-back frames apart), sendmmsg for many frames, and batched
 * ports (?batch=1: a call's frames in one datagram, python-can's maps
 * concatenated; see hcan.h). No allocation after hcan_open.
 */
#include "hcan_impl.h"

#include <arpa/inet.h>
#include <errno.h>
#include <linux/filter.h>
#include <netinet/in.h>
#include <string.h>
#include <unistd.h>

/* Bind the send socket to 127.0.0.1 on a port below the multicast ports
 * runs use (43113 and up). A kernel-chosen ephemeral port (32768-60999)
 * could land on a group port; the send socket has no SO_REUSEADDR, so a
 * python-can bus binding that port later would fail with EADDRINUSE. */
static int hcan_bind_tx_port(int fd, struct sockaddr_in *la)
{
    const uint32_t lo_port = 20000, n_ports = HCAN_UDP_DEFAULT_PORT - 20000;
    uint32_t start = ((uint32_t)getpid() * 2654435761u + (uint32_t)hcan_now_us()) % n_ports;
    for (uint32_t i = 0; i < n_ports; i++) {
        la->sin_port = htons((uint16_t)(lo_port + (start + i) % n_ports));
        if (bind(fd, (const struct sockaddr *)la, sizeof *la) == 0) {
            return 0;
        }
        if (errno != EADDRINUSE) {
            return -errno;
        }
    }
    errno = EADDRINUSE;
    return -EADDRINUSE;
}

/* Our own datagrams, looped back to our receive socket, dropped by the
 * kernel (a classic BPF socket filter: UDP source port == our send port
 * and IPv4 source 127.0.0.1, the same test as hcan_udp_try_recv's): a
 * plant's monitor and every port would otherwise read back each frame it
 * sent, one recvfrom per frame per tick. Best effort: without the filter
 * the receive path still skips them. */
static void hcan_udp_drop_own(int fd, uint16_t port_be)
{
    struct sock_filter code[] = {
        BPF_STMT(BPF_LD | BPF_H | BPF_ABS, 0), /* a UDP socket's filter starts at the UDP header */
        BPF_JUMP(BPF_JMP | BPF_JEQ | BPF_K, ntohs(port_be), 0, 3),
        BPF_STMT(BPF_LD | BPF_W | BPF_ABS, (uint32_t)(SKF_NET_OFF + 12)), /* IPv4 source */
        BPF_JUMP(BPF_JMP | BPF_JEQ | BPF_K, INADDR_LOOPBACK, 0, 1),
        BPF_STMT(BPF_RET | BPF_K, 0),           /* ours: dropped */
        BPF_STMT(BPF_RET | BPF_K, 0xFFFFFFFFu), /* anyone else's: whole */
    };
    struct sock_fprog prog = {.len = (unsigned short)(sizeof code / sizeof code[0]), .filter = code};
    (void)setsockopt(fd, SOL_SOCKET, SO_ATTACH_FILTER, &prog, sizeof prog);
}

int hcan_udp_open(hcan_t *b, const hcan_channel_t *ch, const char **err_msg)
{
    struct in_addr group;
    const struct in_addr lo = {htonl(INADDR_LOOPBACK)};
    if (strchr(ch->name, ':')) {
        return hcan_fail(err_msg, -EAFNOSUPPORT,
                         "udp_multicast:%.64s: IPv6 groups are not supported (use an IPv4 group "
                         "such as 239.74.163.2)",
                         ch->name);
    }
    if (inet_pton(AF_INET, ch->name, &group) != 1) {
        return hcan_fail(err_msg, -EINVAL,
                         "udp_multicast:%.64s: not an IPv4 address (want a group such as "
                         "239.74.163.2)",
                         ch->name);
    }
    if (!IN_MULTICAST(ntohl(group.s_addr))) {
        return hcan_fail(err_msg, -EINVAL,
                         "udp_multicast:%.64s: not a multicast group (want 224.0.0.0/4, e.g. "
                         "239.74.163.2)",
                         ch->name);
    }
    const int one = 1;
    const unsigned char ttl = 1, loop = 1;
    struct sockaddr_in ga = {.sin_family = AF_INET, .sin_port = htons((uint16_t)ch->port),
                             .sin_addr = group};

    /* Receive socket: shared port (REUSEADDR+REUSEPORT like python-can),
     * bound to the group so other groups on the same port stay out, joined
     * on loopback only. */
    b->fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    if (b->fd < 0) {
        return hcan_fail(err_msg, -errno, "udp_multicast: cannot create a UDP socket%s", "");
    }
    const int zero = 0;
    struct ip_mreq mreq = {.imr_multiaddr = group, .imr_interface = lo};
    if (setsockopt(b->fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one) < 0 ||
        setsockopt(b->fd, SOL_SOCKET, SO_REUSEPORT, &one, sizeof one) < 0 ||
        setsockopt(b->fd, IPPROTO_IP, IP_MULTICAST_ALL, &zero, sizeof zero) < 0) {
        return hcan_fail(err_msg, -errno, "udp_multicast: setsockopt failed%s", "");
    }
    /* Bursts (a hub's fan-out, a test's 10,000 frames) must not overflow
     * the default ~200 kB queue; as root FORCE lifts rmem_max, else the
     * kernel caps the plain request silently. */
    const int rcvbuf = 8 << 20;
    if (setsockopt(b->fd, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf, sizeof rcvbuf) < 0) {
        (void)setsockopt(b->fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    }
    if (bind(b->fd, (const struct sockaddr *)&ga, sizeof ga) < 0) {
        return hcan_fail(err_msg, -errno, "udp_multicast:%.64s: cannot bind the group's port",
                         ch->name);
    }
    if (setsockopt(b->fd, IPPROTO_IP, IP_ADD_MEMBERSHIP, &mreq, sizeof mreq) < 0) {
        int e = -errno;
        return hcan_fail(err_msg, e,
                         "udp_multicast:%.64s: cannot join the group on 127.0.0.1 (is lo up? "
                         "run inside tools/in_netns)",
                         ch->name);
    }

    /* Send socket: separate, bound to 127.0.0.1 on a port of its own.
     * Multicast loop delivers our own datagrams to our receive socket; no
     * other socket can hold the same bound port, so "source port == tx
     * port" on receive identifies exactly our own frames (CAN semantics: a
     * node does not hear itself). Egress is pinned to lo twice: by
     * IP_MULTICAST_IF, and by the 127.0.0.1 source address (Linux routes a
     * multicast datagram with a bound source out of that address's device);
     * TTL 1. */
    b->tx_fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (b->tx_fd < 0) {
        return hcan_fail(err_msg, -errno, "udp_multicast: cannot create a UDP socket%s", "");
    }
    struct sockaddr_in la = {.sin_family = AF_INET, .sin_port = 0, .sin_addr = lo};
    socklen_t sl = sizeof la;
    if (setsockopt(b->tx_fd, IPPROTO_IP, IP_MULTICAST_IF, &lo, sizeof lo) < 0 ||
        setsockopt(b->tx_fd, IPPROTO_IP, IP_MULTICAST_TTL, &ttl, sizeof ttl) < 0 ||
        setsockopt(b->tx_fd, IPPROTO_IP, IP_MULTICAST_LOOP, &loop, sizeof loop) < 0) {
        return hcan_fail(err_msg, -errno, "udp_multicast: cannot pin multicast to 127.0.0.1%s",
                         "");
    }
    if (hcan_bind_tx_port(b->tx_fd, &la) < 0 ||
        getsockname(b->tx_fd, (struct sockaddr *)&la, &sl) < 0) {
        return hcan_fail(err_msg, -errno,
                         "udp_multicast: cannot bind a send socket on 127.0.0.1 (is lo up?)%s", "");
    }
    b->tx_port_be = la.sin_port;
    hcan_udp_drop_own(b->fd, la.sin_port);
    /* Connected: the route is looked up once here (an unreachable group
     * fails now, not on the first send) and sendmmsg needs no address. */
    if (connect(b->tx_fd, (const struct sockaddr *)&ga, sizeof ga) < 0) {
        int e = -errno;
        return hcan_fail(err_msg, e,
                         "udp_multicast:%.64s: group unreachable via lo (run inside "
                         "tools/in_netns)",
                         ch->name);
    }
    if (!msgpack_zone_init(&b->zone, 2048)) {
        return hcan_fail(err_msg, -ENOMEM, "udp_multicast: out of memory%s", "");
    }
    for (int i = 0; i < HCAN_BATCH_MAX; i++) {
        b->tx_iov[i].iov_base = b->tx_buf[i];
        b->tx_msgs[i].msg_hdr.msg_iov = &b->tx_iov[i];
        b->tx_msgs[i].msg_hdr.msg_iovlen = 1;
    }
    b->kind = HCAN_UDP;
    b->batch = ch->batch;
    return 0;
}

/* One datagram on the connected send socket. 0 or negative errno. */
static int hcan_send_dgram(hcan_t *bus, const char *buf, size_t len)
{
    for (;;) {
        ssize_t w = send(bus->tx_fd, buf, len, 0);
        if (w == (ssize_t)len) {
            return 0;
        }
        if (w < 0 && errno == EINTR) {
            continue;
        }
        return w < 0 ? -errno : -EIO;
    }
}

/* Batched port: the frames as concatenated maps, as few datagrams as fit
 * HCAN_TX_BATCH_BYTES (one per call in a lockstep tick). */
static int hcan_send_batched(hcan_t *bus, const hal_can_frame_t *frames, int n)
{
    int sent = 0, in_buf = 0;
    size_t len = 0;
    for (int i = 0; i < n; i++) {
        if (!hcan_frame_ok(&frames[i])) {
            break;
        }
        int l = hcan_encode(&frames[i], bus->tx_flat + len, sizeof bus->tx_flat - len);
        if (l == -ENOBUFS && in_buf > 0) {
            int rc = hcan_send_dgram(bus, bus->tx_flat, len);
            if (rc < 0) {
                return sent ? sent : rc;
            }
            sent += in_buf;
            bus->stats.tx_frames += (uint64_t)in_buf;
            in_buf = 0;
            len = 0;
            l = hcan_encode(&frames[i], bus->tx_flat, sizeof bus->tx_flat);
        }
        if (l < 0) {
            break;
        }
        len += (size_t)l;
        in_buf++;
    }
    if (in_buf > 0) {
        int rc = hcan_send_dgram(bus, bus->tx_flat, len);
        if (rc < 0) {
            return sent ? sent : rc;
        }
        sent += in_buf;
        bus->stats.tx_frames += (uint64_t)in_buf;
    }
    return sent == 0 && n > 0 ? -EINVAL : sent;
}

int hcan_udp_send_many(hcan_t *bus, const hal_can_frame_t *frames, int n)
{
    int sent = 0;
    if (bus->batch) {
        return hcan_send_batched(bus, frames, n);
    }
    while (sent < n) {
        int batch = n - sent < HCAN_BATCH_MAX ? n - sent : HCAN_BATCH_MAX;
        for (int i = 0; i < batch; i++) {
            if (!hcan_frame_ok(&frames[sent + i])) {
                return sent ? sent : -EINVAL;
            }
            int len = hcan_encode(&frames[sent + i], bus->tx_buf[i], HCAN_DGRAM_MAX);
            if (len < 0) {
                return sent ? sent : len;
            }
            bus->tx_iov[i].iov_len = (size_t)len;
        }
        int r = sendmmsg(bus->tx_fd, bus->tx_msgs, (unsigned int)batch, 0);
        if (r < 0) {
            if (errno == EINTR) {
                continue;
            }
            return sent ? sent : -errno;
        }
        sent += r;
        bus->stats.tx_frames += (uint64_t)r;
        if (r < batch) {
            break;
        }
    }
    return sent;
}

int hcan_udp_send(hcan_t *bus, const hal_can_frame_t *frame)
{
    int len = hcan_encode(frame, bus->tx_buf[0], HCAN_DGRAM_MAX);
    if (len < 0) {
        return len;
    }
    int rc = hcan_send_dgram(bus, bus->tx_buf[0], (size_t)len);
    if (rc == 0) {
        bus->stats.tx_frames++;
    }
    return rc;
}

/* Batched port: the next frame of the buffered datagram. 1 frame, 0 when
 * it is used up or dropped. The first map that is not a valid frame (or a
 * tail that is not msgpack) is counted once and drops the rest of the
 * datagram: the decode work of one datagram is bounded by its valid frames
 * (64 KiB of 0xff are 65507 msgpack objects, not 65507 decodes). */
static int hcan_next_buffered(hcan_t *b, hal_can_frame_t *f)
{
    while (b->rx_off < b->rx_len) {
        const unsigned char *p = (const unsigned char *)b->rx_buf + b->rx_off;
        size_t left = b->rx_len - b->rx_off;
        size_t used = 0;
        int c = hcan_decode_canonical((const char *)p, left, f, &used);
        if (c == 0) { /* another layout: walk it, then the general decoder */
            used = hcan_mp_walk(p, left);
            c = (used != 0 && hcan_decode((const char *)p, used, &b->zone, f) == 0) ? 1 : -1;
        }
        if (c < 0) {
            b->stats.rx_invalid++;
            break;
        }
        b->rx_off += used;
        if (!hcan_pass_filters(b, f->id)) {
            b->stats.rx_filtered++;
            continue;
        }
        b->stats.rx_frames++;
        return 1;
    }
    b->rx_off = b->rx_len = 0;
    return 0;
}

int hcan_udp_try_recv(hcan_t *b, hal_can_frame_t *f, bool *again)
{
    *again = false;
    if (b->rx_len > 0 && hcan_next_buffered(b, f) == 1) {
        return 1;
    }
    struct sockaddr_in src;
    socklen_t sl = sizeof src;
    /* MSG_TRUNC: r is the real length, so an oversize datagram is seen as
     * invalid rather than decoded from its first bytes. */
    const size_t cap = b->batch ? sizeof b->rx_buf : HCAN_DGRAM_MAX;
    ssize_t r = recvfrom(b->fd, b->rx_buf, cap, MSG_TRUNC, (struct sockaddr *)&src, &sl);
    if (r < 0) {
        if (errno == EAGAIN || errno == EINTR) {
            *again = true;
            return 0;
        }
        return -errno;
    }
    if (src.sin_port == b->tx_port_be && src.sin_addr.s_addr == htonl(INADDR_LOOPBACK)) {
        return 0; /* our own frame looped back */
    }
    b->last_src = ((uint64_t)ntohl(src.sin_addr.s_addr) << 16) | ntohs(src.sin_port);
    if (b->batch && (size_t)r <= cap) {
        b->rx_off = 0;
        b->rx_len = (size_t)r;
        return hcan_next_buffered(b, f);
    }
    if ((size_t)r > cap || hcan_decode(b->rx_buf, (size_t)r, &b->zone, f) < 0) {
        b->stats.rx_invalid++;
        return 0;
    }
    if (!hcan_pass_filters(b, f->id)) {
        b->stats.rx_filtered++;
        return 0;
    }
    b->stats.rx_frames++;
    return 1;
}
