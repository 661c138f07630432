#!/usr/bin/env python3
"""End-to-end check of the rig firmware on a serial port (the QEMU build's pty, or a real rig).

Speaks docs/protocol.md with nothing but the standard library: HELLO → HELLO_ACK, the 400 Hz SAMPLE
stream, ARM, one CMD per SAMPLE, then silence until the watchdog trips, FAULT_CLEAR, ARM, ESTOP.
Prints what it measured (tick spacing from t_us and from host arrival times, command latency,
watchdog-to-0 V in ticks) and exits non-zero on any failed expectation.

Usage: firmware/tools/qemu-check.py PTY [--cmd-mv 1000] [--seconds 3]
       (scripts/qemu-rig prints the PTY path)
"""

import argparse
import os
import select
import statistics
import struct
import sys
import termios
import time
import tty

HELLO, ARM, DISARM, ESTOP, FAULT_CLEAR, CMD = 0x01, 0x02, 0x03, 0x04, 0x05, 0x10
HELLO_ACK, ACK, SAMPLE = 0x81, 0x82, 0x90
PROTOCOL_VERSION = 2
SCHEMA_HASH = 0xD4041A5A
PERIOD_US = 2500


def crc16(data: bytes) -> int:
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def cobs_encode(data: bytes) -> bytes:
    out, block = bytearray(), bytearray()
    for b in data:
        if b == 0:
            out += bytes([len(block) + 1]) + block
            block = bytearray()
        else:
            block.append(b)
            if len(block) == 254:
                out += bytes([255]) + block
                block = bytearray()
    out += bytes([len(block) + 1]) + block
    return bytes(out)


def cobs_decode(data: bytes):
    out, i = bytearray(), 0
    while i < len(data):
        code = data[i]
        if code == 0 or i + code > len(data):
            return None
        out += data[i + 1:i + code]
        i += code
        if code < 255 and i < len(data):
            out.append(0)
    return bytes(out)


def frame(msg_type: int, seq: int, payload: bytes = b"") -> bytes:
    raw = struct.pack("<BBH", msg_type, 0, seq & 0xFFFF) + payload
    raw += struct.pack("<H", crc16(raw))
    return cobs_encode(raw) + b"\x00"


class Link:
    def __init__(self, path: str):
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self.fd)
        termios.tcflush(self.fd, termios.TCIOFLUSH)
        self.buf = bytearray()
        self.rejects = 0

    def send(self, data: bytes):
        view = memoryview(data)
        while view:
            try:
                n = os.write(self.fd, view)
                view = view[n:]
            except BlockingIOError:
                select.select([], [self.fd], [], 0.1)

    def more_buffered(self) -> bool:
        """Whether another complete frame is already here (read without waiting)."""
        try:
            chunk = os.read(self.fd, 4096)
            self.arrival = time.monotonic()
            self.buf += chunk
        except BlockingIOError:
            pass
        return 0 in self.buf

    def frames(self, timeout_s: float):
        """Yields (arrival_s, type, seq, payload) until timeout_s passes without a frame."""
        while True:
            while b"\x00" in self.buf:
                i = self.buf.index(0)
                enc, self.buf = bytes(self.buf[:i]), self.buf[i + 1:]
                if not enc:
                    continue
                raw = cobs_decode(enc)
                if raw is None or len(raw) < 6 or crc16(raw[:-2]) != struct.unpack("<H", raw[-2:])[0]:
                    self.rejects += 1
                    continue
                t, _flags, seq = struct.unpack("<BBH", raw[:4])
                yield self.arrival, t, seq, raw[4:-2]
            ready, _, _ = select.select([self.fd], [], [], timeout_s)
            if not ready:
                return
            try:
                chunk = os.read(self.fd, 4096)
            except BlockingIOError:
                continue
            self.arrival = time.monotonic()
            self.buf += chunk


def sample(payload: bytes) -> dict:
    t_us, c0, c1, aseq, a0, a1, missed, lat, fault, status, late = struct.unpack(
        "<IiiHhhHHBBH", payload)
    return dict(t_us=t_us, counts=(c0, c1), applied_seq=aseq, applied_mv=(a0, a1),
                missed=missed, latency_us=lat, fault=fault, status=status, late_ticks=late)


def stats_us(xs):
    xs = sorted(xs)
    if not xs:
        return "none"
    p99 = xs[min(len(xs) - 1, int(0.99 * len(xs)))]
    return (f"n={len(xs)} mean={statistics.fmean(xs):.1f} sd={statistics.pstdev(xs):.1f} "
            f"min={xs[0]:.0f} p99={p99:.0f} max={xs[-1]:.0f} µs")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("port")
    ap.add_argument("--cmd-mv", type=int, default=1000)
    ap.add_argument("--seconds", type=float, default=3.0)
    args = ap.parse_args()
    link = Link(args.port)
    failures = []

    def expect(ok, what):
        print(("ok    " if ok else "FAIL  ") + what)
        if not ok:
            failures.append(what)

    # 1. HELLO -> HELLO_ACK (resend every 100 ms, up to 2 s: QEMU notices a new pty reader late).
    ack = None
    deadline = time.monotonic() + 2.0
    while ack is None and time.monotonic() < deadline:
        link.send(b"\x00" + frame(HELLO, 0, struct.pack("<HI", PROTOCOL_VERSION, SCHEMA_HASH)))
        for _, t, seq, p in link.frames(0.1):
            if t == HELLO_ACK:
                ack = p
                break
    expect(ack is not None, "HELLO answered by HELLO_ACK")
    if ack is None:
        return 1
    ver, hsh, result, axes, serial, rate, cpr, umpr, dac_bits, wd = struct.unpack("<HIBBIHIIBB", ack[:24])
    expect(result == 0 and ver == PROTOCOL_VERSION and hsh == SCHEMA_HASH,
           f"negotiated: version {ver}, hash {hsh:#010x}, result {result}, {axes} axes, "
           f"{rate} Hz, {cpr} counts/rev, {umpr} µm/rev, {dac_bits}-bit DAC, watchdog {wd} ticks")

    # 2. The stream while disarmed.
    t_rig, t_host, seqs = [], [], []
    end = time.monotonic() + args.seconds
    for arrival, t, seq, p in link.frames(0.5):
        if t == SAMPLE:
            s = sample(p)
            t_rig.append(s["t_us"])
            t_host.append(arrival)
            seqs.append(seq)
        if time.monotonic() > end:
            break
    d_rig = [(b - a) & 0xFFFFFFFF for a, b in zip(t_rig, t_rig[1:])]
    d_host = [(b - a) * 1e6 for a, b in zip(t_host, t_host[1:])]
    gaps = sum(1 for a, b in zip(seqs, seqs[1:]) if (b - a) & 0xFFFF != 1)
    expect(len(t_rig) > 0.9 * 400 * args.seconds, f"{len(t_rig)} SAMPLEs in {args.seconds} s")
    expect(all(d == PERIOD_US for d in d_rig), f"SAMPLE t_us spacing: {stats_us(d_rig)}")
    expect(gaps == 0, f"SAMPLE seq gaps: {gaps}")
    print(f"      host arrival spacing: {stats_us(d_host)}")
    if len(t_host) > 1:
        rate_host = (len(t_host) - 1) / (t_host[-1] - t_host[0])
        rate_rig = (len(t_rig) - 1) / ((t_rig[-1] - t_rig[0]) * 1e-6)
        print(f"      tick rate: {rate_host:.2f} Hz by the host's clock, {rate_rig:.2f} Hz by the rig's")

    # 3. ARM, then answer every SAMPLE with a CMD.
    link.send(frame(ARM, 1))
    armed = False
    for _, t, seq, p in link.frames(0.5):
        if t == ACK and p[0] == ARM:
            armed = p[1] == 0
            break
    expect(armed, "ARM acknowledged OK")
    first = last = None
    lat, applied_ok, missed0 = [], 0, None
    answered = skipped_old = n_samples = 0
    last_answered_seq = None
    end = time.monotonic() + args.seconds
    for _, t, seq, p in link.frames(0.5):
        if t != SAMPLE:
            continue
        s = sample(p)
        if missed0 is None:
            missed0 = s["missed"]
        if first is None:
            first = s
        last = (seq, s)
        if s["latency_us"] != 0xFFFF:
            lat.append(s["latency_us"])
        n_samples += 1
        if s["applied_mv"][0] != 0:
            applied_ok += 1
        if time.monotonic() > end:
            break
        # Answer the newest SAMPLE only: the rig discards a CMD for an older one (stale).
        if link.more_buffered():
            skipped_old += 1
            continue
        link.send(frame(CMD, seq, struct.pack("<hh", args.cmd_mv, 0)))
        answered += 1
        last_answered_seq = seq
    _, s_last = last
    expect(s_last["fault"] == 0 and s_last["status"] & 1, f"armed with no fault after {answered} CMDs")
    expect(applied_ok > 0.9 * n_samples, f"applied_mv {s_last['applied_mv']} mV for {args.cmd_mv} mV "
           f"(8-bit DAC), in {applied_ok} of {n_samples} SAMPLEs")
    expect(s_last["counts"][0] > 10, f"counts moved from {first['counts']} to {s_last['counts']}")
    print(f"      rig-measured command latency: {stats_us(lat)}")
    print(f"      missed commands while answering: {s_last['missed'] - missed0}; SAMPLEs left "
          f"unanswered because a newer one was already here: {skipped_old}; the rig's late "
          f"ticks since boot: {s_last['late_ticks']}")

    # 4. Silence: the watchdog trips after watchdog_ticks (4) missed commands, 0 V at once.
    trip = None
    after = []
    for _, t, seq, p in link.frames(0.5):
        if t != SAMPLE:
            continue
        s = sample(p)
        after.append((seq, s))
        if s["fault"] != 0 and trip is None:
            trip = (seq, s)
        if trip is not None and (seq - trip[0]) % 65536 >= 3:
            break
    expect(trip is not None and trip[1]["fault"] == 1, f"watchdog fault latched: {trip and trip[1]['fault']}")
    if trip:
        ticks = (trip[0] - last_answered_seq) % 65536
        # The CMD answering sample k is applied from tick k+1: the watchdog ticks count from there.
        expect(ticks - 1 == wd, f"watchdog tripped {ticks - 1} ticks after the last command started "
               f"(SAMPLE {trip[0]}, last answered {last_answered_seq}): "
               f"{(ticks - 1) * PERIOD_US / 1000:.1f} ms")
        next_samples = [s for q, s in after if (q - trip[0]) % 65536 == 1]
        expect(bool(next_samples) and next_samples[0]["applied_mv"] == (0, 0),
               f"0 V over the period after the trip: {next_samples and next_samples[0]['applied_mv']}")

    # 5. ARM refused while latched; FAULT_CLEAR, ARM, ESTOP, FAULT_CLEAR.
    def control(msg, seq):
        link.send(frame(msg, seq))
        for _, t, q, p in link.frames(0.5):
            if t == ACK and q == seq:
                return p
        return None

    a = control(ARM, 10)
    expect(a is not None and a[1] == 2 and a[2] == 1, f"ARM refused while latched: {a and list(a)}")
    a = control(FAULT_CLEAR, 11)
    expect(a is not None and a[2] == 0, f"FAULT_CLEAR: {a and list(a)}")
    a = control(ARM, 12)
    expect(a is not None and a[1] == 0, f"ARM again: {a and list(a)}")
    a = control(ESTOP, 13)
    expect(a is not None and a[2] == 2 and not a[3] & 1, f"ESTOP latched fault 2, disarmed: {a and list(a)}")
    a = control(FAULT_CLEAR, 14)
    expect(a is not None and a[2] == 0, f"FAULT_CLEAR: {a and list(a)}")
    expect(link.rejects == 0, f"frames rejected by this client: {link.rejects}")
    print("PASS" if not failures else f"FAILED: {len(failures)}")
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
