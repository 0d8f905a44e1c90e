"""A host that stalls past a command's deadline still takes the ACK that came meanwhile.

A busy host (or a starved test process) can wake up after the deadline with the device's
ACK already in the port's buffer; the command must read it before it times out. Here a
port stands in for the device: right after a command the host stalls in its wait for
bytes, its clock moves past the deadline and the ACK arrives, deterministically.
"""

from __future__ import annotations

import os

import pytest

from gimbalkit.devices.bridge.protocol import Ack, AckResult, FrameDecoder, Info, RequestInfo, encode_frame
from gimbalkit.devices.bridge.source import BridgeSource, BridgeTimeoutError


class StallingPort:
    """A pyserial-like port: after each command the host stalls for ``stall_s`` in its wait
    for bytes, and the device's ACK (``answer``) arrives meanwhile."""

    def __init__(self, clock: list, stall_s: float, answer: bool = True) -> None:
        self.clock, self.stall_s, self.answer = clock, stall_s, answer
        self.buffer = bytearray()
        self.pending = bytearray()
        self.decoder = FrameDecoder(synced=True)  # the host's frames start on a boundary
        self._r, self._w = os.pipe()
        os.write(self._w, b"x")  # always "readable": select returns at once

    @property
    def in_waiting(self) -> int:
        self.clock[0] += 0.001  # every look at the port takes a little time
        if self.pending:  # the host's first look after the command: it stalls, the ACK comes
            self.clock[0] += self.stall_s
            self.buffer += self.pending
            self.pending.clear()
            return 0
        return len(self.buffer)

    def read(self, n: int = 1) -> bytes:
        out = bytes(self.buffer[:n])
        del self.buffer[:n]
        return out

    def write(self, data: bytes) -> int:
        for f in self.decoder.feed(bytes(data)):
            if self.answer:
                # a delimiter first: the host's decoder syncs on it
                ack = Ack(seq=1, cmd_type=f.TYPE, result=AckResult.ACCEPTED, cmd_seq=f.seq)
                self.pending += b"\x00" + encode_frame(ack)
            else:
                self.clock[0] += self.stall_s
        return len(data)

    def fileno(self) -> int:
        return self._r

    def reset_input_buffer(self) -> None:
        self.buffer.clear()

    def close(self) -> None:
        os.close(self._r)
        os.close(self._w)


def source(port: StallingPort, clock: list) -> BridgeSource:
    src = BridgeSource("/dev/stalling", clock=lambda: clock[0], reconnect=False)
    src._ser = port  # connected, without the open handshake (INFO) this test is not about
    return src


def test_an_ack_waiting_after_a_stall_past_the_deadline_is_taken():
    clock = [100.0]
    port = StallingPort(clock, stall_s=5.0)
    src = source(port, clock)
    assert src.set_servos(1500, 1600).result == AckResult.ACCEPTED
    assert clock[0] > 100.0 + src.command_timeout  # the deadline had passed
    port.close()


def test_no_ack_after_the_deadline_is_still_a_timeout_naming_the_command():
    clock = [100.0]
    port = StallingPort(clock, stall_s=5.0, answer=False)
    src = source(port, clock)
    with pytest.raises(BridgeTimeoutError, match=r"no ACK to SET_SERVOS \(sent 1 times"):
        src.set_servos(1500, 1600)
    port.close()


class InfoStallingPort(StallingPort):
    """A port whose device answers REQUEST_INFO with INFO while the host, just back from an
    empty read, stalls past the open's deadline before it looks again."""

    INFO = Info(seq=2, t_us=1_000, acc_lsb_per_g=4096, gyr_lsb_per_dps_x10=164, rate_hz=1000)

    @property
    def in_waiting(self) -> int:
        self.clock[0] += 0.001
        return len(self.buffer)

    def read(self, n: int = 1) -> bytes:
        out = super().read(n)
        if not out and self.pending:  # nothing yet; the host is descheduled, INFO arrives
            self.clock[0] += self.stall_s
            self.buffer += self.pending
            self.pending.clear()
        return out

    def write(self, data: bytes) -> int:
        for f in self.decoder.feed(bytes(data)):
            if f.TYPE == RequestInfo.TYPE:
                self.pending += b"\x00" + encode_frame(self.INFO)
        return len(data)


def test_an_info_waiting_after_a_stall_past_the_open_deadline_is_taken():
    clock = [100.0]
    port = InfoStallingPort(clock, stall_s=5.0)
    src = source(port, clock)
    assert src._await_info(1.0).rate_hz == 1000
    assert clock[0] > 101.0  # the deadline had passed
    port.close()
