"""``--view [HOST:PORT]``: where the live view listens.

Loopback (``127.0.0.1:8765``) unless an address is given: ``--view`` alone or
``--view :9000`` stay on loopback; another host (``0.0.0.0:8765``, a LAN address) must be
written out.
"""

from __future__ import annotations

from gimbalkit.errors import ConfigError

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


def parse_address(text: str | None, option: str = "--view") -> tuple[str, int]:
    """``HOST:PORT`` (either part optional) to ``(host, port)``.

    Parameters
    ----------
    text : str or None
        ``None`` or ``""`` for the default; ``"HOST"``, ``":PORT"``, ``"HOST:PORT"``,
        ``"[::1]:PORT"``. Port 0 picks a free port.
    option : str
        Named in the error.

    Returns
    -------
    (str, int)

    Raises
    ------
    ConfigError
        A port that is not an integer in 0-65535, or an empty bracketed host.
    """
    if not text:
        return DEFAULT_HOST, DEFAULT_PORT
    text = text.strip()
    if text.startswith("["):  # [IPv6]:port
        host, sep, rest = text[1:].partition("]")
        if not sep or not host:
            raise ConfigError(f"{option} {text!r}: an IPv6 address is written [ADDR]:PORT")
        port_text = rest[1:] if rest.startswith(":") else rest
    elif text.count(":") > 1:
        raise ConfigError(f"{option} {text!r}: write an IPv6 address in brackets, [ADDR]:PORT")
    else:
        host, _, port_text = text.partition(":")
    host = host or DEFAULT_HOST
    if not port_text:
        return host, DEFAULT_PORT
    try:
        port = int(port_text)
    except ValueError:
        raise ConfigError(f"{option} {text!r}: the port {port_text!r} is not a number") from None
    if not 0 <= port <= 65535:
        raise ConfigError(f"{option} {text!r}: the port must be in 0-65535")
    return host, port


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and loopback addresses (127.0.0.0/8, ::1)."""
    import ipaddress

    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "is_loopback", "parse_address"]
