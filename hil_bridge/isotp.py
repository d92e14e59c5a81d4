"""ISO 15765-2 over classic CAN driven by lockstep ticks (deterministic: no
wall-clock timers): the host side of the firmware's shared ISO-TP receiver,
used by every vehicle that takes a text mission (the helicopter's FCL on
``FCL_ISOTP_REQ/RSP``, the service robot's RCL on ``RCL_ISOTP_REQ/RSP``)."""

from __future__ import annotations

from typing import Any

import can

from hil_bridge import proto
from hil_bridge.errors import ConfigError

#: ISO 15765-2 padding byte of the firmware's ISO-TP
PAD = 0xCC


def ids(prefix: str) -> tuple[int, int]:
    """The request and response ids of a mission channel, ``PREFIX_ISOTP_REQ`` /
    ``PREFIX_ISOTP_RSP`` in the DBC (``"FCL"``, ``"RCL"``)."""
    return proto.frame_id(f"{prefix}_ISOTP_REQ"), proto.frame_id(f"{prefix}_ISOTP_RSP")


def isotp_segment(payload: bytes) -> list[bytes]:
    """ISO 15765-2 frames for ``payload`` (classic CAN, normal addressing),
    padded to 8 bytes: an SF, or an FF followed by the CFs."""
    n = len(payload)
    if not 1 <= n <= 4095:
        raise ConfigError(f"ISO-TP payload of {n} bytes (1..4095)")
    if n <= 7:
        return [bytes([n]) + payload + bytes([PAD] * (7 - n))]
    frames = [bytes([0x10 | (n >> 8), n & 0xFF]) + payload[:6]]
    sn, i = 1, 6
    while i < n:
        chunk = payload[i:i + 7]
        frames.append(bytes([0x20 | sn]) + chunk + bytes([PAD] * (7 - len(chunk))))
        sn = (sn + 1) & 0xF
        i += 7
    return frames


class IsoTpSender:
    """Sends ISO-TP messages on ``req_id``, one at a time, waiting for the
    receiver's flow control on ``rsp_id``; time is the lockstep tick (N_Bs
    timeout in ticks)."""

    def __init__(self, send: Any, req_id: int, rsp_id: int, n_bs_ticks: int = 1000) -> None:
        self._send = send
        self.req_id = req_id
        self.rsp_id = rsp_id
        self.queue: list[bytes] = []
        self._cfs: list[bytes] = []
        self._wait_since: int | None = None
        self._block_left = 0
        self.n_bs_ticks = n_bs_ticks
        self.sent_messages = 0
        self.aborted = 0
        #: messages given up for want of flow control (N_Bs), oldest first: the
        #: sender may queue them again (the receiver never saw their first frame)
        self.timed_out: list[bytes] = []
        self._msg = b""

    def _frame(self, data: bytes) -> None:
        self._send(can.Message(arbitration_id=self.req_id, is_extended_id=False, data=data))

    @property
    def busy(self) -> bool:
        """A message is being sent."""
        return self._wait_since is not None or bool(self._cfs)

    def send_text(self, text: str) -> None:
        """Queue one message (the text's UTF-8 bytes)."""
        self.queue.append(text.encode())

    def on_frame(self, msg: can.Message) -> None:
        """Flow control from the receiver."""
        if msg.arbitration_id != self.rsp_id or msg.is_extended_id or not msg.data:
            return
        if msg.data[0] >> 4 != 3 or self._wait_since is None:
            return
        fs = msg.data[0] & 0xF
        if fs == 0:
            self._block_left = msg.data[1] if len(msg.data) > 1 else 0
            self._wait_since = None
        elif fs == 2:  # overflow: the receiver will not take it
            self._cfs = []
            self._wait_since = None
            self.aborted += 1

    def step(self, tick: int) -> None:
        """Send what can be sent now."""
        if self._wait_since is not None:
            if tick - self._wait_since > self.n_bs_ticks:
                self._cfs, self._wait_since = [], None
                self.aborted += 1
                self.timed_out.append(self._msg)
            return
        if self._cfs:
            n = len(self._cfs) if self._block_left == 0 else min(self._block_left, len(self._cfs))
            for f in self._cfs[:n]:
                self._frame(f)
            self._cfs = self._cfs[n:]
            if self._cfs and self._block_left:
                self._wait_since = tick
            return
        if self.queue:
            self._msg = self.queue.pop(0)
            frames = isotp_segment(self._msg)
            self._frame(frames[0])
            self.sent_messages += 1
            if len(frames) > 1:
                self._cfs = frames[1:]
                self._wait_since = tick
