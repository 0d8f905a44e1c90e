"""Fixtures of the I2C driver tests: a fake SMBus on a virtual clock, and two helpers."""

from __future__ import annotations

import pytest

from gimbalsim.smbus import FakeSMBus


@pytest.fixture
def bus() -> FakeSMBus:
    """A fresh fake bus; its ``clock`` is virtual, so waits cost nothing."""
    return FakeSMBus(1)


@pytest.fixture
def drive():
    """``drive(bus, model, driver_cls, **kw)``: attach the model, build the driver on the
    bus's clock and ``begin()`` it."""

    def _drive(bus, model, driver_cls, **kw):
        bus.attach(model)
        driver = driver_cls(bus, sleep=bus.clock.sleep, **kw)
        driver.begin()
        return driver

    return _drive


@pytest.fixture
def next_sample():
    """``next_sample(bus, driver, dt=0.02)``: let ``dt`` s pass, then read one sample."""

    def _next(bus, driver, dt=0.02):
        bus.clock.sleep(dt)
        return driver.read_sample(bus.clock.now())

    return _next
