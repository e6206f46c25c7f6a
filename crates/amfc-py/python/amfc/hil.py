"""The controller's end of the loop split at UDP, in pure Python (docs/hil.md).

``amfc plant-server`` serves a scenario's plant (its valve, and the sensing end of its sensors)
over UDP; :class:`PlantClient` is a controller's side of that link for a controller written in
Python: ``client.hello()`` gives measurement 0, ``client.step(i_ma)`` sends the command for the
latest measurement and returns the next one. The datagrams are the documented fixed layout
(little-endian; a 24-byte header ``AMFC``, version, kind, sequence number, t_s; then the fields
as doubles), so this module needs only :mod:`socket` and :mod:`struct`: it imports nothing of
the Rust extension and can be copied to a machine without amfc.

Examples
--------
>>> import amfc.hil
>>> amfc.hil.pack_command(7, 3.5e-4, 5.25).hex()
'414d4643010002000700000000000000c7bab88d06f0363f0000000000001540'
>>> m = amfc.hil.unpack_measurement(amfc.hil.pack_measurement(3, 1.5e-4, 0.015, 0.001, 2.0, 1e6, False))
>>> (m.seq, m.v_meas_m_per_s, m.watchdog)
(3, 0.001, False)
"""

from __future__ import annotations

import math
import socket
import struct
import time
from dataclasses import dataclass
from typing import Dict, Optional, Tuple, Union

__all__ = [
    "COMMAND",
    "HELLO",
    "MAGIC",
    "MEASUREMENT",
    "MalformedDatagram",
    "Measurement",
    "PlantClient",
    "VERSION",
    "pack_command",
    "pack_hello",
    "pack_measurement",
    "unpack_measurement",
]

#: The first four bytes of every datagram with a header.
MAGIC = b"AMFC"
#: The version of the format.
VERSION = 1
#: The header's ``kind`` of a measurement (the plant's end to the controller's).
MEASUREMENT = 1
#: The header's ``kind`` of a command (the controller's end to the plant's).
COMMAND = 2
#: The header's ``kind`` of a hello (the controller's end announcing itself).
HELLO = 3

_HEADER = struct.Struct("<4sHHQd")  # magic, version, kind, sequence number, t_s: 24 bytes
_MEASUREMENT = struct.Struct("<5d")  # r, v_meas, a_meas, p_l, watchdog: 40 bytes
_COMMAND = struct.Struct("<d")  # i_ma: 8 bytes


class MalformedDatagram(ValueError):
    """A datagram that is not a measurement of the format; ``reason`` says why: ``"size"``,
    ``"magic"``, ``"version"``, ``"kind"`` or ``"non_finite"`` (a measured velocity that is not
    finite).

    Examples
    --------
    >>> import amfc.hil
    >>> try:
    ...     amfc.hil.unpack_measurement(b"AMFC")
    ... except amfc.hil.MalformedDatagram as e:
    ...     print(e.reason)
    size
    """

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class Measurement:
    """What the plant's end sent for controller instant ``seq``: the sensing end's reading at
    ``t_s`` and the plant's watchdog.

    ``a_meas_m_per_s2`` is NaN when the controller's end makes the acceleration (the scenario's
    ``sensor.acceleration = "differentiate"``). With raw framing ``seq`` is counted here and
    ``t_s`` is None.

    Examples
    --------
    >>> import amfc.hil
    >>> amfc.hil.Measurement(0, 0.0, 0.015, 0.0, 0.0, 0.0, False).watchdog
    False
    """

    seq: int
    t_s: Optional[float]
    r_m_per_s: float
    v_meas_m_per_s: float
    a_meas_m_per_s2: float
    p_l_pa: float
    watchdog: bool


def pack_hello(raw: bool = False) -> bytes:
    """A hello: the header alone (24 bytes), or an empty datagram with raw framing.

    Parameters
    ----------
    raw : bool
        Without the header.

    Returns
    -------
    bytes

    Examples
    --------
    >>> import amfc.hil
    >>> len(amfc.hil.pack_hello()), len(amfc.hil.pack_hello(raw=True))
    (24, 0)
    """
    return b"" if raw else _HEADER.pack(MAGIC, VERSION, HELLO, 0, 0.0)


def pack_command(seq: int, t_s: float, i_ma: float, raw: bool = False) -> bytes:
    """The command ``i_ma`` for measurement ``seq`` (at ``t_s``): 32 bytes, or 8 raw.

    Parameters
    ----------
    seq : int
        The sequence number of the measurement it answers.
    t_s : float
        That measurement's time (s).
    i_ma : float
        The valve current (mA), finite.
    raw : bool
        Without the header.

    Returns
    -------
    bytes

    Raises
    ------
    ValueError
        For a current that is not finite (the plant would count it as malformed and ignore it).

    Examples
    --------
    >>> import amfc.hil
    >>> len(amfc.hil.pack_command(0, 0.0, 1.0)), len(amfc.hil.pack_command(0, 0.0, 1.0, raw=True))
    (32, 8)
    """
    if not math.isfinite(i_ma):
        raise ValueError(f"i_ma must be finite (got {i_ma})")
    body = _COMMAND.pack(i_ma)
    return body if raw else _HEADER.pack(MAGIC, VERSION, COMMAND, seq, t_s) + body


def pack_measurement(
    seq: int,
    t_s: float,
    r_m_per_s: float,
    v_meas_m_per_s: float,
    a_meas_m_per_s2: float,
    p_l_pa: float,
    watchdog: bool,
    raw: bool = False,
) -> bytes:
    """Measurement ``seq`` at ``t_s``: 64 bytes, or 40 raw (what the plant's end sends; for a
    plant of your own, or a test).

    Parameters
    ----------
    seq : int
        The controller instant's index k.
    t_s : float
        t_k (s).
    r_m_per_s, v_meas_m_per_s, a_meas_m_per_s2, p_l_pa : float
        The command, the measured velocity and acceleration, the load pressure.
    watchdog : bool
        Whether the plant's watchdog holds the valve at 0 mA.
    raw : bool
        Without the header.

    Returns
    -------
    bytes

    Examples
    --------
    >>> import amfc.hil
    >>> len(amfc.hil.pack_measurement(0, 0.0, 0.015, 0.0, 0.0, 0.0, False))
    64
    """
    body = _MEASUREMENT.pack(r_m_per_s, v_meas_m_per_s, a_meas_m_per_s2, p_l_pa, 1.0 if watchdog else 0.0)
    return body if raw else _HEADER.pack(MAGIC, VERSION, MEASUREMENT, seq, t_s) + body


def unpack_measurement(data: bytes, raw: bool = False, seq: int = 0) -> Measurement:
    """The measurement in ``data``.

    Parameters
    ----------
    data : bytes
        One datagram.
    raw : bool
        Without the header (then ``seq`` is the sequence number it is given).
    seq : int
        Raw framing only: the sequence number counted by the caller.

    Returns
    -------
    Measurement

    Raises
    ------
    MalformedDatagram
        When ``data`` is not a measurement: its size, magic, version or kind, or a measured
        velocity that is not finite.

    Examples
    --------
    >>> import amfc.hil
    >>> amfc.hil.unpack_measurement(amfc.hil.pack_measurement(5, 2.5e-4, 0.015, 0.01, -3.0, 2e6, True)).seq
    5
    """
    if raw:
        if len(data) != _MEASUREMENT.size:
            raise MalformedDatagram("size", f"a raw measurement has 40 bytes (got {len(data)})")
        t_s: Optional[float] = None
        fields = _MEASUREMENT.unpack(data)
    else:
        if len(data) < _HEADER.size:
            raise MalformedDatagram("size", f"a datagram has at least 24 bytes (got {len(data)})")
        magic, version, kind, seq, t_s = _HEADER.unpack_from(data)
        if magic != MAGIC:
            raise MalformedDatagram("magic", f"the magic is not AMFC (got {magic!r})")
        if version != VERSION:
            raise MalformedDatagram("version", f"version {VERSION} expected (got {version})")
        if kind != MEASUREMENT:
            raise MalformedDatagram("kind", f"kind {MEASUREMENT} (a measurement) expected (got {kind})")
        if len(data) != _HEADER.size + _MEASUREMENT.size:
            raise MalformedDatagram("size", f"a measurement has 64 bytes (got {len(data)})")
        fields = _MEASUREMENT.unpack_from(data, _HEADER.size)
    r, v, a, p_l, watchdog = fields
    if not math.isfinite(v):
        raise MalformedDatagram("non_finite", f"the measured velocity is not finite (got {v})")
    return Measurement(seq, t_s, r, v, a, p_l, watchdog != 0.0)


def _address(plant: Union[str, Tuple[str, int]]) -> Tuple[str, int]:
    """``"127.0.0.1:9000"``, ``"udp:127.0.0.1:9000"``, ``"[::1]:9000"`` or a (host, port) pair."""
    if isinstance(plant, tuple):
        return plant
    text = plant[4:] if plant.startswith("udp:") else plant
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit():
        raise ValueError(f"plant {plant!r}: expected IP:PORT, like 127.0.0.1:9000")
    return host.strip("[]"), int(port)


class PlantClient:
    """A controller's end of the UDP link to ``amfc plant-server`` (or any plant that speaks
    the format), in lockstep: each :meth:`step` sends the command for the latest measurement and
    waits for the next one, sending its datagram again every ``retry_s`` until ``timeout_s``.

    Parameters
    ----------
    plant : str or (str, int)
        The plant's address: ``"127.0.0.1:9000"`` (or ``"udp:127.0.0.1:9000"``, or a pair).
    bind : (str, int), optional
        The local address (default: any address, a port the OS chooses).
    timeout_s : float
        How long to wait for a measurement before :class:`TimeoutError`.
    retry_s : float
        How long to wait before sending the last datagram again (not with ``raw``).
    raw : bool
        Datagrams without the header (the plant's ``--raw``).

    Attributes
    ----------
    counts : dict
        What came that was not taken: ``"duplicate"``, ``"out_of_order"``, ``"foreign"`` (from
        another sender), ``"malformed"``; and ``"lost"`` (sequence numbers skipped),
        ``"resent"`` (datagrams sent again).

    Examples
    --------
    A PI of your own against a plant server on the loopback (the whole example, with the server
    started and the comparison with :func:`amfc.simulate`: ``examples/hil_python_controller.py``):

    >>> import amfc.hil
    >>> def run(address, pi, periods):  # doctest: +SKIP
    ...     with amfc.hil.PlantClient(address) as plant:
    ...         m = plant.hello()
    ...         for _ in range(periods):
    ...             m = plant.step(pi(m.t_s, m.r_m_per_s, m.v_meas_m_per_s, m.a_meas_m_per_s2))
    ...         plant.send(pi(m.t_s, m.r_m_per_s, m.v_meas_m_per_s, m.a_meas_m_per_s2))
    ...         return m
    >>> with amfc.hil.PlantClient("udp:127.0.0.1:9000") as plant:
    ...     plant.plant
    ('127.0.0.1', 9000)
    """

    def __init__(
        self,
        plant: Union[str, Tuple[str, int]],
        bind: Optional[Tuple[str, int]] = None,
        timeout_s: float = 1.0,
        retry_s: float = 0.005,
        raw: bool = False,
    ):
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"timeout_s must be finite and > 0 (got {timeout_s})")
        if not (math.isfinite(retry_s) and retry_s > 0):
            raise ValueError(f"retry_s must be finite and > 0 (got {retry_s})")
        self.plant = _address(plant)
        family = socket.AF_INET6 if ":" in self.plant[0] else socket.AF_INET
        self._socket = socket.socket(family, socket.SOCK_DGRAM)
        self._socket.bind(bind if bind is not None else ("", 0))
        self._peer: Optional[Tuple[str, int]] = None
        self.timeout_s = timeout_s
        self.retry_s = retry_s
        self.raw = raw
        self.measurement: Optional[Measurement] = None
        self._last_sent = b""
        self.counts: Dict[str, int] = dict.fromkeys(
            ("duplicate", "out_of_order", "foreign", "malformed", "lost", "resent"), 0
        )

    def __enter__(self) -> PlantClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Closes the socket.

        Examples
        --------
        >>> import amfc.hil
        >>> plant = amfc.hil.PlantClient("127.0.0.1:9")
        >>> plant.close()
        """
        self._socket.close()

    def _send(self, data: bytes) -> None:
        self._last_sent = data
        self._socket.sendto(data, self.plant)

    def _receive(self) -> Measurement:
        """The next measurement newer than the latest, with retransmissions, or TimeoutError."""
        expect = 0 if self.measurement is None else self.measurement.seq + 1
        give_up = time.monotonic() + self.timeout_s
        retry_at = time.monotonic() + self.retry_s
        while True:
            now = time.monotonic()
            if now >= give_up:
                raise TimeoutError(
                    f"no measurement from the plant at {self.plant[0]}:{self.plant[1]} within {self.timeout_s} s"
                )
            until = give_up if self.raw else min(retry_at, give_up)
            self._socket.settimeout(max(until - now, 1e-6))
            try:
                data, sender = self._socket.recvfrom(2048)
            except (socket.timeout, BlockingIOError, ConnectionRefusedError):
                if not self.raw and time.monotonic() >= retry_at:
                    self.counts["resent"] += 1
                    self._socket.sendto(self._last_sent, self.plant)
                    retry_at = time.monotonic() + self.retry_s
                continue
            if self._peer is None:
                self._peer = sender
            elif sender != self._peer:
                self.counts["foreign"] += 1
                continue
            try:
                m = unpack_measurement(data, self.raw, expect)
            except MalformedDatagram:
                self.counts["malformed"] += 1
                continue
            if m.seq < expect:
                self.counts["duplicate" if m.seq + 1 == expect else "out_of_order"] += 1
                continue
            self.counts["lost"] += m.seq - expect
            self.measurement = m
            return m

    def hello(self) -> Measurement:
        """Says hello to the plant and returns its measurement 0 (or the latest, to a plant
        already running).

        Returns
        -------
        Measurement

        Raises
        ------
        TimeoutError
            When no measurement came within ``timeout_s``.

        Examples
        --------
        >>> import amfc.hil
        >>> with amfc.hil.PlantClient("127.0.0.1:9") as plant:  # doctest: +SKIP
        ...     m = plant.hello()
        """
        self._send(pack_hello(self.raw))
        return self._receive()

    def step(self, i_ma: float) -> Measurement:
        """Sends the command ``i_ma`` for the latest measurement and returns the next one.

        Parameters
        ----------
        i_ma : float
            The valve current (mA), finite; the plant limits it to its valve's range.

        Returns
        -------
        Measurement

        Raises
        ------
        ValueError
            For a current that is not finite, or before :meth:`hello`.
        TimeoutError
            When no measurement came within ``timeout_s``.

        Examples
        --------
        >>> import amfc.hil
        >>> with amfc.hil.PlantClient("127.0.0.1:9") as plant:  # doctest: +SKIP
        ...     m = plant.hello()
        ...     m = plant.step(5.0)
        """
        self.send(i_ma)
        return self._receive()

    def send(self, i_ma: float) -> None:
        """Sends the command ``i_ma`` for the latest measurement without waiting for another:
        the last period's (the plant records it with its last sample).

        Parameters
        ----------
        i_ma : float
            The valve current (mA), finite.

        Raises
        ------
        ValueError
            For a current that is not finite, or before :meth:`hello`.

        Examples
        --------
        >>> import amfc.hil
        >>> with amfc.hil.PlantClient("127.0.0.1:9") as plant:
        ...     plant.send(1.0)
        Traceback (most recent call last):
        ...
        ValueError: no measurement to answer yet: call hello() first
        """
        if self.measurement is None:
            raise ValueError("no measurement to answer yet: call hello() first")
        m = self.measurement
        self._send(pack_command(m.seq, m.t_s if m.t_s is not None else 0.0, i_ma, self.raw))
