"""Register descriptors, axis maps and the fake bus's smbus2 behaviour."""

from __future__ import annotations

import errno

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gimbalkit.devices.i2c.device import AxisMap
from gimbalkit.devices.i2c.registers import Bit, Bits, Block, RegisterAccessor, Struct, UInt8
from gimbalsim.smbus import FakeSMBus, RegisterModel, i2c_msg


class Plain(RegisterModel):
    name = "plain"
    default_address = 0x50


class Banked(RegisterModel):
    """Two banks switched by writing bank << 4 to 0x7F (ICM-20948 style)."""

    name = "banked"
    default_address = 0x51

    def reset_registers(self):
        self.banks = {0: bytearray(256), 1: bytearray(256)}
        self.bank = 0

    def write_reg(self, reg, value):
        if reg == 0x7F:
            self.bank = (value >> 4) & 1
        else:
            self.mem[reg] = value


class Chip:
    ctrl = UInt8(0x10)
    mode = Bits(0x10, lsb=2, width=3)
    flag = Bit(0x10, 7)
    ident = UInt8(0x0F, readonly=True)
    word_be = Struct(0x20, ">h")
    triple_le = Struct(0x20, "<3h")
    blob = Block(0x40, 45)
    b1 = UInt8(0x05, bank=1)
    b0 = UInt8(0x05, bank=0)

    def __init__(self, bus, address, **kw):
        self.regs = RegisterAccessor(bus, address, **kw)


@pytest.fixture
def fake():
    bus = FakeSMBus()
    model = bus.attach(Plain())
    return bus, model, Chip(bus, 0x50)


def test_bitfield_read_modify_write_keeps_other_bits(fake):
    bus, model, chip = fake
    chip.ctrl = 0b1000_0011
    chip.mode = 0b101
    assert model.mem[0x10] == 0b1001_0111
    assert chip.mode == 0b101 and chip.flag
    chip.flag = False
    assert model.mem[0x10] == 0b0001_0111
    with pytest.raises(ValueError, match="does not fit in 3 bit"):
        chip.mode = 8


def test_struct_endianness(fake):
    bus, model, chip = fake
    model.mem[0x20:0x26] = bytes([0x12, 0x34, 0xFF, 0xFE, 0x00, 0x80])
    assert chip.word_be == 0x1234  # high byte first (InvenSense)
    assert chip.triple_le == (0x3412, -257, -32768)  # low byte first (AKM, Bosch, ST)
    with pytest.raises(ValueError, match="must start with '<' or '>'"):
        Struct(0x00, "h")


def test_read_only_register_refuses_writes(fake):
    _, _, chip = fake
    with pytest.raises(AttributeError, match="read-only"):
        chip.ident = 1


def test_long_reads_and_writes_are_split_at_the_32_byte_smbus_limit(fake):
    bus, model, chip = fake
    data = bytes(range(45))
    chip.blob = data
    assert bytes(model.mem[0x40 : 0x40 + 45]) == data
    assert chip.blob == data
    sizes = [len(x.data) for x in bus.log]
    assert max(sizes) <= 32 and sizes == [32, 13, 32, 13]
    assert [x.register for x in bus.log] == [0x40, 0x60, 0x40, 0x60]


def test_auto_increment_flag_is_ored_on_multibyte_transfers_only():
    bus = FakeSMBus()
    bus.attach(Plain())
    regs = RegisterAccessor(bus, 0x50, auto_increment_flag=0x80)
    regs.read(0x28, 6)
    regs.read_u8(0x27)
    assert [x.register for x in bus.log] == [0xA8, 0x27]


def test_bank_selection_is_cached_and_forgotten_after_errors():
    bus = FakeSMBus()
    model = bus.attach(Banked())
    chip = Chip(bus, 0x51, bank_register=0x7F)
    chip.b1 = 7
    chip.b1 = 8
    chip.b0 = 9
    assert model.banks[1][0x05] == 8 and model.banks[0][0x05] == 9
    bank_writes = [x for x in bus.log if x.register == 0x7F]
    assert [x.data for x in bank_writes] == [b"\x10", b"\x00"]  # one switch each way
    chip.regs.forget_bank()
    chip.b0 = 1
    assert [x.data for x in bus.log if x.register == 0x7F][-1] == b"\x00"


def test_accessor_rejects_reserved_addresses_and_oversized_bytes(fake):
    bus, _, chip = fake
    with pytest.raises(ValueError, match="7-bit range"):
        RegisterAccessor(bus, 0x80)
    with pytest.raises(ValueError, match="does not fit a byte"):
        chip.ctrl = 256


# ---- axis maps -------------------------------------------------------------------------------
def test_axis_map_matrix_and_inverse():
    m = AxisMap("+y +x -z")
    assert np.array_equal(m.matrix, [[0, 1, 0], [1, 0, 0], [0, 0, -1]])
    assert np.allclose(m.apply([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    r = AxisMap("-z +x -y")
    assert np.allclose(r.inverse().matrix, r.matrix.T)
    assert np.allclose(r.inverse().apply(r.apply([1.0, 2.0, 3.0])), [1.0, 2.0, 3.0])


@pytest.mark.parametrize("spec", ["+x +y", "+x +x +z", "+x +y +w", "+xy +y +z"])
def test_axis_map_rejects_bad_specs(spec):
    with pytest.raises(ValueError, match="axis map"):
        AxisMap(spec)


@given(st.permutations([0, 1, 2]), st.lists(st.sampled_from([-1, 1]), min_size=3, max_size=3))
def test_axis_map_is_a_signed_permutation(perm, signs):
    spec = " ".join(("-" if s < 0 else "+") + "xyz"[i] for i, s in zip(perm, signs))
    m = AxisMap(spec).matrix
    assert np.allclose(m @ m.T, np.eye(3))
    assert sorted(np.abs(m).sum(axis=0)) == [1, 1, 1]


# ---- the fake bus keeps smbus2's interface and limits ---------------------------------------------
def test_block_limit_is_32_bytes_like_smbus2(fake):
    bus, _, _ = fake
    assert len(bus.read_i2c_block_data(0x50, 0, 32)) == 32
    with pytest.raises(ValueError, match="over 32 bytes"):
        bus.read_i2c_block_data(0x50, 0, 33)
    with pytest.raises(ValueError, match="cannot exceed 32 bytes"):
        bus.write_i2c_block_data(0x50, 0, [0] * 33)


def test_absent_address_raises_errno_121(fake):
    bus, _, _ = fake
    with pytest.raises(OSError) as info:
        bus.read_byte_data(0x33, 0)
    assert info.value.errno == 121


def test_word_data_is_low_byte_first_and_rdwr_reads_past_32(fake):
    bus, model, _ = fake
    bus.write_word_data(0x50, 0x30, 0xBEEF)
    assert model.mem[0x30:0x32] == b"\xef\xbe" and bus.read_word_data(0x50, 0x30) == 0xBEEF
    model.mem[0x00:0x40] = bytes(range(64))
    wr, rd = i2c_msg.write(0x50, [0x00]), i2c_msg.read(0x50, 64)
    bus.i2c_rdwr(wr, rd)
    assert list(rd) == list(range(64)) and len(rd) == 64
    bus.i2c_rdwr(i2c_msg.write(0x50, [0x70, 1, 2, 3]))
    assert model.mem[0x70:0x73] == b"\x01\x02\x03"


def test_closed_bus_and_context_manager():
    with FakeSMBus(1) as bus:
        bus.attach(Plain())
        bus.read_byte_data(0x50, 0)
    with pytest.raises(OSError) as info:
        bus.read_byte_data(0x50, 0)
    assert info.value.errno == errno.EBADF


@pytest.mark.parametrize("code", [121, 5, 110, 16])
def test_injected_errors_by_count(fake, code):
    bus, _, _ = fake
    fault = bus.inject(code, count=2, address=0x50, ops=["read"])
    bus.write_byte_data(0x50, 1, 1)  # writes are not affected
    for _ in range(2):
        with pytest.raises(OSError) as info:
            bus.read_byte_data(0x50, 1)
        assert info.value.errno == code
    assert bus.read_byte_data(0x50, 1) == 1 and fault.raised == 2


def test_injected_errors_by_probability_are_reproducible(fake):
    bus, _, _ = fake

    def failures():
        bus.clear_faults()
        bus.inject(5, probability=0.3, seed=42)
        n = 0
        for _ in range(400):
            try:
                bus.read_byte_data(0x50, 0)
            except OSError:
                n += 1
        return n

    first = failures()
    assert 80 < first < 160 and failures() == first
    with pytest.raises(ValueError, match="count=N or probability"):
        bus.inject(5)


def test_fake_accepts_smbus2s_own_i2c_msg_objects(fake):
    smbus2 = pytest.importorskip("smbus2")  # Linux only (imports fcntl)
    bus, model, _ = fake
    model.mem[0x10:0x30] = bytes(range(100, 132))
    wr, rd = smbus2.i2c_msg.write(0x50, [0x10]), smbus2.i2c_msg.read(0x50, 32)
    bus.i2c_rdwr(wr, rd)
    assert list(rd) == list(range(100, 132))
