"""UDP on loopback with faults injected at the socket layer.

Every agent owns one :class:`UdpEndpoint`: a datagram socket bound to
``127.0.0.1`` (port chosen by the kernel), nothing else is ever bound or
addressed. Sending goes through a :class:`FaultyLink` per destination, which
decides (seeded) whether the datagram is out of radio range (beyond R_d),
dropped, delayed (latency plus uniform jitter) or held back behind the next
one (reordering); position and velocity noise is added to the values sent.
The decisions are drawn in a fixed order per send, so a run is reproducible
whatever the timing.
"""
from __future__ import annotations

import heapq
import select
import socket
import struct
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from fwca_fdm.scenario.spec import CommsConfig
from fwca_fdm.sim.transport.message import MessageError, StateMessage

LOOPBACK = "127.0.0.1"
#: Linux SO_TIMESTAMPNS (= SCM_TIMESTAMPNS): the kernel stamps each datagram on arrival
#: (CLOCK_REALTIME), so latency is measured at arrival, not when the agent gets round to reading
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
_TIMESPEC = struct.Struct("@qq")
#: receive buffer asked for: a few hundred datagrams in flight per agent
RCVBUF_BYTES = 1 << 20


@dataclass
class SendStats:
    """What one sender did on one link.

    Attributes
    ----------
    attempted : int
        Messages for this link while the receiver was within R_d.
    out_of_range : int
        Messages not sent because the receiver was beyond R_d.
    dropped : int
        Messages dropped by the injector.
    delayed : int
        Messages held for a positive delay.
    held_back : int
        Messages held behind the next one (reordering).
    sent : int
        Datagrams that reached ``sendto``.
    """

    attempted: int = 0
    out_of_range: int = 0
    dropped: int = 0
    delayed: int = 0
    held_back: int = 0
    sent: int = 0


@dataclass
class ReceiveStats:
    """What one receiver saw on one link.

    Attributes
    ----------
    received : int
        Valid datagrams received.
    reordered : int
        Datagrams older than (or equal to) the newest already held; discarded.
    latency_s : list of float, s
        Receive minus send wall time of every datagram.
    age_s : list of float, s
        Age of the newest message at each decision that used one.
    stale : int
        Decisions that used a message not sent in the current period.
    """

    received: int = 0
    reordered: int = 0
    latency_s: list = field(default_factory=list)
    age_s: list = field(default_factory=list)
    stale: int = 0


class UdpEndpoint:
    """One agent's socket on 127.0.0.1.

    Parameters
    ----------
    index : int
        Agent index (the sender field of its messages).
    """

    def __init__(self, index: int):
        self.index = index
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
            if sys.platform.startswith("linux"):
                self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
            self.sock.bind((LOOPBACK, 0))
            self.sock.setblocking(False)
        except OSError:
            self.sock.close()
            raise
        self.address = self.sock.getsockname()
        self.malformed = 0

    def send(self, data: bytes, address) -> None:
        if address[0] != LOOPBACK:
            raise ValueError(f"only loopback addresses are used, got {address[0]}")
        self.sock.sendto(data, address)

    def receive(self, timeout_s: float) -> list:
        """Datagrams that arrive within ``timeout_s`` (0: only those already queued).

        Returns
        -------
        list of (StateMessage, float)
            Message and its arrival time (wall clock, ``time.time`` scale). Malformed datagrams are counted and skipped.
        """
        out = []
        if timeout_s > 0.0:
            ready, _, _ = select.select([self.sock], [], [], timeout_s)
            if not ready:
                return out
        while True:
            try:
                data, anc, _, _ = self.sock.recvmsg(65536, 64)
            except BlockingIOError:
                return out
            now = time.time()
            for level, kind, raw in anc:
                if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(raw) >= _TIMESPEC.size:
                    sec, nsec = _TIMESPEC.unpack_from(raw)
                    now = sec + 1e-9 * nsec
            try:
                out.append((StateMessage.unpack(data), now))
            except MessageError:
                self.malformed += 1

    def close(self) -> None:
        self.sock.close()


class FaultyLink:
    """Fault injection on one directed link, at the socket layer.

    Parameters
    ----------
    config : CommsConfig
        Latency, jitter, drop, reorder and noise settings.
    rng : numpy.random.Generator
        This link's own stream.
    """

    def __init__(self, config: CommsConfig, rng: np.random.Generator):
        self.config = config
        self.rng = rng
        self.stats = SendStats()
        self._held: bytes | None = None

    def plan(self, msg: StateMessage, in_range: bool):
        """Decide the fate of one message.

        Returns
        -------
        list of (float, bytes)
            ``(delay_s, datagram)`` to send (a held-back datagram rides behind
            the new one with the same delay); empty when nothing leaves.
        """
        cfg, st = self.config, self.stats
        # Always the same draws per message, so the stream does not depend on the branch.
        u_drop, u_jit, u_reo = self.rng.random(3)
        noise = self.rng.normal(0.0, 1.0, 4)
        if not in_range:
            st.out_of_range += 1
            return []
        st.attempted += 1
        if u_drop < cfg.drop_probability:
            st.dropped += 1
            return []
        if cfg.position_noise_m > 0.0 or cfg.velocity_noise_mps > 0.0:
            msg = StateMessage(msg.sender, msg.seq, msg.t_sim_s, msg.t_wall_s,
                               msg.pos_m + cfg.position_noise_m * noise[:2],
                               msg.vel_mps + cfg.velocity_noise_mps * noise[2:], msg.psi_rad,
                               msg.pred_t0_s, msg.pred_step_s, msg.pred_pos_m)
        data = msg.pack()
        delay = cfg.latency_s + cfg.jitter_s * u_jit
        if delay > 0.0:
            st.delayed += 1
        if u_reo < cfg.reorder_probability and self._held is None:
            st.held_back += 1
            self._held = data
            return []
        out = [(delay, data)]
        if self._held is not None:
            out.append((delay, self._held))
            self._held = None
        return out


class Outbox:
    """Datagrams waiting for their due time, released in due order.

    Times are simulated seconds (lockstep clock) or wall seconds (real time).
    """

    def __init__(self):
        self._heap: list = []
        self._count = 0

    def put(self, due: float, dest: int, data: bytes) -> None:
        heapq.heappush(self._heap, (due, self._count, dest, data))
        self._count += 1

    def next_due(self) -> float | None:
        return self._heap[0][0] if self._heap else None

    def pop_due(self, now: float, eps: float = 1e-9) -> list:
        out = []
        while self._heap and self._heap[0][0] <= now + eps:
            _, _, dest, data = heapq.heappop(self._heap)
            out.append((dest, data))
        return out
