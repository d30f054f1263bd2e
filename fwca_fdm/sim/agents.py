"""One agent per UAV, talking over UDP on loopback (the paper's section V set-up).

Every UAV is an :class:`Agent`: its own thread, its own socket, its own law
memory (its row of the buffer latch), path segment and path follower (L1 or
MPC). Each control period it broadcasts its state as a datagram
(:mod:`fwca_fdm.sim.transport.message`) and flies on what it has received.

The :class:`AgentNetwork` is the coordinator behind the :class:`Simulator`:
the simulator still owns time, physics, logging and status and calls
:meth:`AgentNetwork.step` where it would call the in-process broadcast, the
guidance and the law. Two clocks:

* **lockstep**: the coordinator runs a send phase (every agent sends, the
  socket-layer injector decides what leaves) and a receive phase (every agent
  reads exactly the datagrams that left for it), so the run does not depend
  on thread timing; with a perfect network it equals the in-process
  broadcast bit for bit.
* **realtime**: periods are paced at T of wall clock; after sending, an agent
  listens for ``window`` seconds and flies on whatever arrived. Message age
  is then measured (wall clock), not modelled.

The law is evaluated per agent from that agent's own picture: arrays of the
simulator's shape ``(n, ...)`` whose row i is the agent's own state and what
it received (other rows repeat it), so the law's row i is computed by the same
numpy code on the same numbers as in-process; only row i is used.
"""
from __future__ import annotations

import queue
import threading
import time

import numpy as np

from fwca_fdm.errors import InputError
from fwca_fdm.law.decide import Decision, LawState, decide
from fwca_fdm.law.params import LawParams
from fwca_fdm.law.variants import Variant
from fwca_fdm.scenario.spec import Scenario
from fwca_fdm.sim.guidance import PathSet, advance_segments, l1_command
from fwca_fdm.sim.mpc import NeighbourPlan, PathMpc
from fwca_fdm.sim.transport.message import StateMessage
from fwca_fdm.sim.transport.udp import FaultyLink, Outbox, ReceiveStats, UdpEndpoint

#: how long the coordinator waits for an agent's answer before declaring it failed, s
REPLY_TIMEOUT_S = 10.0
#: real time: fraction of the period an agent listens after sending before it decides
LISTEN_FRACTION = 0.2


class AgentError(RuntimeError):
    """An agent failed or stopped answering; the run is ended (all agents stopped)."""


class Agent(threading.Thread):
    """One UAV: socket, law memory, path follower; driven by its inbox.

    Parameters
    ----------
    index : int
    scenario : Scenario
    params : LawParams
        Effective parameters of the variant.
    variant : Variant
    paths : PathSet
        All reference paths (the agent follows row ``index``).
    endpoint : UdpEndpoint
        This agent's socket (bound by the coordinator so addresses are known).
    addresses : list of (str, int)
        Every agent's address.
    replies : queue.Queue
        Where answers go (shared by all agents).
    realtime : bool
    seed_seq : numpy.random.SeedSequence
        Seeds this agent's link injectors.
    """

    def __init__(self, index, scenario: Scenario, params: LawParams, variant: Variant, paths: PathSet,
                 endpoint: UdpEndpoint, addresses, replies: queue.Queue, realtime: bool,
                 seed_seq: np.random.SeedSequence):
        super().__init__(name=f"fwca-agent-{scenario.ids[index]}", daemon=True)
        n = scenario.n
        self.index, self.n = index, n
        self.params, self.variant, self.paths = params, variant, paths
        self.comms = scenario.comms
        self.guidance = scenario.guidance
        self.period_s = params.control_period_s
        self.endpoint, self.addresses, self.replies = endpoint, list(addresses), replies
        self.realtime = realtime
        self.inbox: queue.Queue = queue.Queue()
        rngs = [np.random.default_rng(s) for s in seed_seq.spawn(n)]
        self.links = {j: FaultyLink(self.comms, rngs[j]) for j in range(n) if j != index}
        self.rx = {j: ReceiveStats() for j in range(n) if j != index}
        self.outbox = Outbox()
        self.newest: dict = {}
        self.latch_row = np.zeros(n, dtype=bool)
        self.last_emergency_rps = 0.0
        self.seg_idx = 0
        self.mpc = (PathMpc(scenario.uavs[index].path_m, scenario.guidance.mpc, params.omega_max_rps,
                            self.period_s) if scenario.guidance.kind == "mpc" else None)
        self._plan_t0 = None
        self._received_now = 0

    # -- thread ------------------------------------------------------------
    def run(self) -> None:
        try:
            while True:
                timeout = None
                if self.realtime and self.outbox.next_due() is not None:
                    timeout = max(0.0, self.outbox.next_due() - time.time())
                try:
                    cmd = self.inbox.get(timeout=timeout)
                except queue.Empty:
                    self._flush(time.time())
                    continue
                if cmd[0] == "stop":
                    return
                if cmd[0] == "send":
                    self.replies.put(("sent", self.index, self._send(*cmd[1:])))
                elif cmd[0] == "decide":
                    self.replies.put(("cmd", self.index, self._decide(*cmd[1:])))
        except BaseException as exc:  # noqa: BLE001 - reported to the coordinator, which ends the run
            self.replies.put(("fault", self.index, exc))
        finally:
            self.endpoint.close()

    # -- sending -----------------------------------------------------------
    def _flush(self, now: float) -> np.ndarray:
        counts = np.zeros(self.n, dtype=int)
        for dest, data in self.outbox.pop_due(now):
            self.endpoint.send(data, self.addresses[dest])
            self.links[dest].stats.sent += 1
            counts[dest] += 1
        return counts

    def _send(self, k: int, t_s: float, own, in_range_row) -> np.ndarray:
        now = time.time() if self.realtime else t_s
        counts = self._flush(now)
        pos, vel, psi = own
        pred, t0 = np.zeros((0, 2)), 0.0
        if self.mpc is not None and self._plan_t0 is not None:
            pred, t0 = self.mpc.pred_pos_m, self._plan_t0
        msg = StateMessage(self.index, k, t_s, time.time(), pos, vel, psi, t0, self.period_s, pred)
        for j, link in self.links.items():
            for delay, data in link.plan(msg, bool(in_range_row[j])):
                if delay > 0.0:
                    self.outbox.put(now + delay, j, data)
                else:
                    self.endpoint.send(data, self.addresses[j])
                    link.stats.sent += 1
                    counts[j] += 1
        return counts

    # -- receiving and deciding ---------------------------------------------
    def _take(self, batch) -> None:
        for msg, t_recv in batch:
            self._received_now += 1
            j = msg.sender
            if j not in self.rx:
                continue
            st = self.rx[j]
            st.received += 1
            st.latency_s.append(t_recv - msg.t_wall_s)
            old = self.newest.get(j)
            if old is not None and msg.seq <= old.seq:
                st.reordered += 1
                continue
            self.newest[j] = msg

    def _receive(self, expected: int, deadline: float) -> None:
        self._received_now = 0
        if not self.realtime:
            give_up = time.time() + REPLY_TIMEOUT_S
            self._take(self.endpoint.receive(0.0))
            while self._received_now < expected:
                left = give_up - time.time()
                if left <= 0.0:
                    raise AgentError(f"agent {self.index}: {self._received_now} of {expected} datagrams arrived")
                self._take(self.endpoint.receive(min(left, 0.5)))
            return
        while True:
            now = time.time()
            self._flush(now)
            due = self.outbox.next_due()
            wait = deadline - now if due is None else min(deadline, due) - now
            if wait <= 0.0 and now >= deadline:
                self._take(self.endpoint.receive(0.0))
                return
            self._take(self.endpoint.receive(max(wait, 1e-4)))

    def _decide(self, k: int, t_s: float, own, expected: int, deadline: float, last_cmd: float) -> dict:
        self._receive(expected, deadline)
        i, n, cfg = self.index, self.n, self.comms
        pos, vel, psi = own
        know_pos = np.repeat(pos[None], n, axis=0)
        know_vel = np.repeat(vel[None], n, axis=0)
        know_psi = np.full(n, psi)
        valid = np.zeros(n, dtype=bool)
        now_wall = time.time()
        plans = []
        for j, msg in sorted(self.newest.items()):  # index order, as in-process
            age = (now_wall - msg.t_wall_s) if self.realtime else (t_s - msg.t_sim_s)
            if age > cfg.max_age_s:
                continue
            st = self.rx[j]
            st.age_s.append(age)
            st.stale += int(msg.seq != k)
            p = msg.pos_m + msg.vel_mps * age if cfg.extrapolate else msg.pos_m
            know_pos[j], know_vel[j], know_psi[j], valid[j] = p, msg.vel_mps, msg.psi_rad, True
            if len(msg.pred_pos_m):
                plans.append(NeighbourPlan(msg.pred_pos_m, msg.pred_t0_s, msg.pred_step_s, msg.vel_mps))
        know_pos[i], know_vel[i], know_psi[i] = pos, vel, psi
        segs = np.zeros(n, dtype=int)
        segs[i] = self.seg_idx
        segs = advance_segments(know_pos, segs, self.paths)
        self.seg_idx = int(segs[i])
        solve_s = float("nan")
        if self.mpc is None:
            nominal = l1_command(know_pos, know_vel, segs, self.paths, self.guidance.l1_m,
                                 self.params.omega_max_rps)
        else:
            nominal = np.zeros(n)
            nominal[i] = self.mpc.command(t_s, pos, psi, np.linalg.norm(know_vel, axis=-1)[i], self.seg_idx,
                                          last_cmd, tuple(plans))
            self._plan_t0 = t_s
            solve_s = self.mpc.solve_times_s[-1]
        latch = np.zeros((n, n), dtype=bool)
        latch[i] = self.latch_row
        last = np.zeros(n)
        last[i] = self.last_emergency_rps
        nb_valid = np.zeros((n, n), dtype=bool)
        nb_valid[:] = valid
        dec = decide(know_pos, know_vel, know_psi, np.broadcast_to(know_pos, (n, n, 2)),
                     np.broadcast_to(know_vel, (n, n, 2)), nb_valid, nominal,
                     LawState(latch, last), self.params, self.variant)
        self.latch_row = dec.state.latch[i].copy()
        self.last_emergency_rps = float(dec.state.last_emergency_rps[i])
        return {"nominal": nominal[i], "cmd": dec.omega_cmd_rps[i], "raw": dec.omega_raw_rps[i],
                "danger": bool(dec.danger[i]), "n_conflicts": int(dec.n_conflicts[i]),
                "conflict": dec.conflict[i].copy(), "latch": self.latch_row, "last": self.last_emergency_rps,
                "solve_s": solve_s}

    def link_report(self) -> dict:
        """Send and receive statistics of this agent's links."""
        return {"send": {j: link.stats for j, link in self.links.items()},
                "receive": dict(self.rx), "pending": len(self.outbox._heap),
                "malformed": self.endpoint.malformed}


class AgentNetwork:
    """Coordinator of n UDP agents (lockstep or real-time clock).

    Parameters
    ----------
    scenario : Scenario
    params : LawParams
        Effective parameters of the variant.
    variant : Variant
    paths : PathSet
    """

    def __init__(self, scenario: Scenario, params: LawParams, variant: Variant, paths: PathSet):
        if not isinstance(variant, Variant):
            # an agent keeps its own row of the paper law's memory (latch, last command); the
            # baselines' memories have other shapes and are not split per agent yet
            raise InputError(f"transport 'udp' flies the paper's law and its variants only, not {variant.name!r}",
                             key="comms.transport", file=scenario.source or None)
        self.scenario, self.params = scenario, params
        self.n = scenario.n
        self.realtime = scenario.comms.clock == "realtime"
        self.period_s = params.control_period_s
        self.replies: queue.Queue = queue.Queue()
        self.agents: list = []
        self._endpoints: list = []
        self._t0_wall = None
        self.overruns = 0
        self.max_lateness_s = 0.0
        self.closed = False
        try:
            self._endpoints = [UdpEndpoint(i) for i in range(self.n)]
            addresses = [e.address for e in self._endpoints]
            seeds = np.random.SeedSequence([scenario.seed, 0x5544_5000]).spawn(self.n)
            for i in range(self.n):
                self.agents.append(Agent(i, scenario, params, variant, paths, self._endpoints[i], addresses,
                                         self.replies, self.realtime, seeds[i]))
            for a in self.agents:
                a.start()
        except BaseException:
            self.close()
            raise

    def _gather(self, kind: str) -> list:
        out = [None] * self.n
        for _ in range(self.n):
            try:
                tag, i, value = self.replies.get(timeout=REPLY_TIMEOUT_S)
            except queue.Empty:
                missing = [self.scenario.ids[i] for i in range(self.n) if out[i] is None]
                raise AgentError(f"agents {', '.join(missing)} did not answer within {REPLY_TIMEOUT_S:g} s") from None
            if tag == "fault":
                if isinstance(value, KeyboardInterrupt):
                    raise KeyboardInterrupt
                raise AgentError(f"agent {self.scenario.ids[i]} failed: {type(value).__name__}: {value}") from value
            out[i] = value
        return out

    def step(self, k: int, t_s: float, pos_m, vel_mps, psi_rad, last_cmd_rps):
        """One control period of every agent.

        Parameters
        ----------
        k : int
            Period index (the sequence number of the messages).
        t_s : float, s
        pos_m, vel_mps : ndarray, shape (n, 2)
            True states (each agent gets its own row: its own navigation).
        psi_rad : ndarray, rad, shape (n,)
        last_cmd_rps : ndarray, rad/s, shape (n,)
            Commands flown in the last period.

        Returns
        -------
        omega_nominal_rps : ndarray, rad/s, shape (n,)
        decision : Decision
            Rows assembled from the agents' own decisions.
        """
        if self.closed:
            raise AgentError("the agent network is closed")
        n = self.n
        # Radio range: the medium knows the true geometry (same expression as the law's distance).
        dist = np.linalg.norm(pos_m[:, None, :] - pos_m[None, :, :], axis=-1)
        in_range = dist <= self.params.r_detect_m
        deadline = 0.0
        if self.realtime:
            if self._t0_wall is None:
                self._t0_wall = time.time()
            tick = self._t0_wall + k * self.period_s
            late = time.time() - tick
            if late > 0.0:
                self.overruns += int(late > 0.1 * self.period_s)
                self.max_lateness_s = max(self.max_lateness_s, late)
            else:
                time.sleep(-late)
            deadline = max(tick, time.time()) + LISTEN_FRACTION * self.period_s
        owns = [(np.array(pos_m[i]), np.array(vel_mps[i]), float(psi_rad[i])) for i in range(n)]
        for i, a in enumerate(self.agents):
            a.inbox.put(("send", k, t_s, owns[i], in_range[i]))
        expected = np.sum(self._gather("sent"), axis=0)
        for i, a in enumerate(self.agents):
            a.inbox.put(("decide", k, t_s, owns[i], int(expected[i]), deadline, float(last_cmd_rps[i])))
        res = self._gather("cmd")
        pick = lambda key, dtype=float: np.array([r[key] for r in res], dtype=dtype)
        self.solve_s = pick("solve_s")
        state = LawState(np.stack([r["latch"] for r in res]), pick("last"))
        dec = Decision(pick("cmd"), pick("raw"), pick("danger", bool), pick("n_conflicts", int),
                       np.stack([r["conflict"] for r in res]), state)
        return pick("nominal"), dec

    def close(self) -> None:
        """Stop every agent and close every socket (idempotent)."""
        if self.closed:
            return
        self.closed = True
        for a in self.agents:
            a.inbox.put(("stop",))
        for a in self.agents:
            if a.is_alive():
                a.join(timeout=REPLY_TIMEOUT_S)
        for e in self._endpoints:
            e.close()

    def report(self) -> dict:
        """Per-link statistics (``"A->B"``) and clock figures, for the run's metrics."""
        ids = self.scenario.ids
        links = {}
        for a in self.agents:
            rep_src = a.link_report()
            for j, snd in rep_src["send"].items():
                rcv = self.agents[j].rx[a.index]
                lat = np.asarray(rcv.latency_s) * 1e3
                age = np.asarray(rcv.age_s) * 1e3
                stat = lambda x, f: round(float(f(x)), 4) if len(x) else None
                links[f"{ids[a.index]}->{ids[j]}"] = {
                    "attempted": snd.attempted, "out_of_range": snd.out_of_range,
                    "dropped_injected": snd.dropped, "delayed_injected": snd.delayed,
                    "held_back_injected": snd.held_back, "sent": snd.sent,
                    "received": rcv.received, "lost": snd.attempted - rcv.received,
                    "loss_fraction": round(1.0 - rcv.received / snd.attempted, 4) if snd.attempted else None,
                    "reordered": rcv.reordered, "stale_uses": rcv.stale, "uses": len(rcv.age_s),
                    # wall-clock latency only in real time: lockstep metrics stay reproducible
                    **({"latency_ms_median": stat(lat, np.median), "latency_ms_p95": stat(lat, lambda x: np.percentile(x, 95)),
                        "latency_ms_max": stat(lat, np.max)} if self.realtime else {}),
                    "age_ms_median": stat(age, np.median), "age_ms_p95": stat(age, lambda x: np.percentile(x, 95)),
                    "age_ms_max": stat(age, np.max),
                }
        return {"transport": "udp", "clock": "realtime" if self.realtime else "lockstep",
                "listen_window_s": LISTEN_FRACTION * self.period_s if self.realtime else None,
                "overruns": self.overruns, "max_lateness_ms": round(self.max_lateness_s * 1e3, 3),
                "links": links}
