"""gimbalsim's pytest plugin: the simulated twins as fixtures for your own tests.

Installed with gimbalsim (the ``pytest11`` entry point ``gimbalsim``), so every test of a
project that has gimbalkit installed can ask for these fixtures without a conftest:

=====================  ===================================================================
fixture                gives
=====================  ===================================================================
``serial_imu``         factory: a started :class:`~gimbalsim.serial_imu.SerialIMUSimulator`
                       on a pty (bridge frames or WitMotion packets), optionally
                       fast-forwarding on simulated time
``dynamixel_bus``      factory: a started :class:`~gimbalsim.dynamixel_sim.DynamixelBusSim`
                       (servo ids, model and so protocol, faults per servo)
``fake_smbus``         factory: a :class:`~gimbalsim.smbus.FakeSMBus` with chip models
                       attached, on a virtual clock
``bridge_board``       factory: the real firmware in simavr
                       (:class:`~gimbalsim.bridge_sim.BridgeSimulator`); the test is
                       skipped, saying which packages are missing, without the toolchain
=====================  ===================================================================

Each factory takes the simulator's own keywords; a marker of the same name sets a test's
defaults (``@pytest.mark.serial_imu(protocol="wit", rate_hz=100)``), and keywords given
to the factory win. Everything a factory started is stopped after the test.
"""

from __future__ import annotations

import pytest

#: marker name -> what it parameterises (registered with pytest).
MARKERS = {
    "serial_imu": "serial_imu(**kw): defaults for the serial_imu fixture (SerialIMUSimulator keywords)",
    "dynamixel_bus": "dynamixel_bus(**kw): defaults for the dynamixel_bus fixture (ids, model, faults, ...)",
    "fake_smbus": "fake_smbus(*chips, **kw): defaults for the fake_smbus fixture (chip names or models)",
    "bridge_board": "bridge_board(**kw): defaults for the bridge_board fixture (BridgeSimulator keywords)",
}


def pytest_configure(config) -> None:
    """Register the markers (so ``--strict-markers`` accepts them)."""
    for name, text in MARKERS.items():
        config.addinivalue_line("markers", f"{name}: {text}")


def _marker_defaults(request, name: str) -> tuple[tuple, dict]:
    marker = request.node.get_closest_marker(name)
    return (tuple(marker.args), dict(marker.kwargs)) if marker is not None else ((), {})


@pytest.fixture
def serial_imu(request):
    """Factory of started serial IMU twins: ``serial_imu(**kw) -> SerialIMUSimulator``.

    Keywords are :class:`~gimbalsim.serial_imu.SerialIMUSimulator`'s (``protocol``,
    ``rate_hz``, ``motion``, ``faults``, ``with_mag``, ``noise``, ``seed``,
    ``fast_forward``, ...). With ``fast_forward=True`` the twin runs on simulated time,
    as fast as the client reads; pass ``clock=twin.clock`` to the client::

        def test_ten_seconds(serial_imu):
            twin = serial_imu(rate_hz=200, fast_forward=True)
            with BridgeSource(twin.port, clock=twin.clock) as src:
                ...
    """
    from gimbalsim.serial_imu import SerialIMUSimulator

    _, defaults = _marker_defaults(request, "serial_imu")
    started: list = []

    def make(**kw) -> SerialIMUSimulator:
        sim = SerialIMUSimulator(**{**defaults, **kw}).start()
        started.append(sim)
        return sim

    yield make
    for sim in reversed(started):
        sim.stop()
        if sim.error is not None:
            raise sim.error


@pytest.fixture
def dynamixel_bus(request):
    """Factory of started Dynamixel bus twins: ``dynamixel_bus(ids=(1, 2), model="xl430",
    faults={id: ServoFaults(...)}, **kw) -> DynamixelBusSim``.

    ``model`` picks the protocol (``"ax12"`` speaks 1.0, the X series 2.0); ``models``
    maps ids to other models; ``faults`` maps ids to
    :class:`~gimbalsim.dynamixel_sim.ServoFaults` (no reply, corrupt checksum,
    hardware error). Open ``bus.port`` with ``dynamixel-sdk`` or gimbalkit's driver.
    With ``fast_forward=True`` the servos move on simulated time, ``bus.clock`` (packets'
    wire time plus what the client sleeps on ``bus.clock.sleep``).
    """
    from gimbalsim.dynamixel_sim import DynamixelBusSim

    _, defaults = _marker_defaults(request, "dynamixel_bus")
    started: list = []

    def make(**kw) -> DynamixelBusSim:
        opts = {"ids": (1, 2), **defaults, **kw}
        faults = opts.pop("faults", None) or {}
        bus = DynamixelBusSim(**opts)
        for servo_id, f in faults.items():
            bus.servo(servo_id).faults = f
        started.append(bus.start())
        return bus

    yield make
    for bus in reversed(started):
        bus.stop()


def _chip_model(chip):
    from gimbalsim import smbus

    if not isinstance(chip, str):
        return chip
    models = {
        "mpu6050": smbus.MPU6050Model,
        "mpu9250": smbus.MPU9250Model,
        "icm20948": smbus.ICM20948Model,
        "bno055": smbus.BNO055Model,
        "lsm6dsox": smbus.LSM6DSOXModel,
        "lis3mdl": smbus.LIS3MDLModel,
        "pca9685": smbus.PCA9685Model,
    }
    try:
        return models[chip.lower()]()
    except KeyError:
        raise ValueError(f"unknown chip {chip!r}; known: {', '.join(sorted(models))}") from None


@pytest.fixture
def fake_smbus(request):
    """Factory of fake I2C buses: ``fake_smbus("mpu6050", PCA9685Model(), ...) -> FakeSMBus``.

    Chips are names (``mpu6050``, ``mpu9250``, ``icm20948``, ``bno055``, ``lsm6dsox``,
    ``lis3mdl``, ``pca9685``: the model at its default address) or model objects; the
    bus runs on its own :class:`~gimbalsim.smbus.VirtualClock` (``bus.clock``), so give
    a driver ``sleep=bus.clock.sleep`` and a source ``clock=bus.clock.now``.
    """
    from gimbalsim.smbus import FakeSMBus

    args, defaults = _marker_defaults(request, "fake_smbus")

    def make(*chips, **kw) -> FakeSMBus:
        bus = FakeSMBus(**{**defaults, **kw})
        for chip in chips or args:
            bus.attach(_chip_model(chip))
        return bus

    return make


@pytest.fixture
def bridge_board(request):
    """Factory of the real bridge firmware in simavr: ``bridge_board(**kw) -> BridgeSimulator``
    (started; keywords are :class:`~gimbalsim.bridge_sim.BridgeSimulator`'s). Skips the
    test, naming the missing Debian packages, when the AVR toolchain or simavr is absent."""
    from gimbalsim.bridge_sim import BridgeSimulator, BridgeSimUnavailable, toolchain_missing

    missing = toolchain_missing()
    if missing:
        pytest.skip(f"bridge_board needs the firmware toolchain: apt-get install {' '.join(missing)}")
    _, defaults = _marker_defaults(request, "bridge_board")
    started: list = []

    def make(**kw) -> BridgeSimulator:
        sim = BridgeSimulator(**{**defaults, **kw})
        try:
            sim.start()
        except BridgeSimUnavailable as exc:
            pytest.skip(f"bridge_board: {exc}")
        started.append(sim)
        return sim

    yield make
    for sim in reversed(started):
        sim.stop()
