"""gimbalsim: simulated twins of gimbalkit's hardware, for tests and demos with no hardware.

The simulators are a public part of the product: import them to test your own code
against buses you do not have. gimbalkit itself never imports gimbalsim (only its
``demo`` command and the tests do).
"""

__all__: list[str] = []
