"""`spader gateway`: the Modbus/TCP server emulating the APAX controller's tag memory.

Memory comes from the tag map (``gateway.tags``) as a pymodbus 3.16 ``SimDevice``.
Writes are allowed per block by peer address: the setpoint and job-status blocks only from
the service's addresses, the feedback, job and parts blocks only from the PLC's; any other write
(or one that spans two blocks) gets exception 2 (illegal data address) and changes nothing.
Reads are open. The
feedback the PLC writes to holding registers 100.. is mirrored into input registers 0..,
which the gateway's action is the only writer of.

Optionally (``--tls-port``, 802 by convention) it also listens for Modbus/TCP Security:
MBAP over TLS 1.2+, a client certificate signed by the cell's CA required, the same
allowlists by peer address behind it.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import ssl
import struct
from contextvars import ContextVar
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict
from pymodbus.constants import ExcCodes
from pymodbus.pdu.device import ModbusDeviceIdentification
from pymodbus.server import ModbusTcpServer, ModbusTlsServer
from pymodbus.server.requesthandler import ServerRequestHandler
from pymodbus.simulator import DataType, SimData, SimDevice

from . import tags
from .client import EventLoop, Port, loop_factory

log = logging.getLogger("spader.gateway")

_PEER: ContextVar[str] = ContextVar("modbus_peer", default="")
_WRITE_CODES = {5, 6, 15, 16, 22, 23}
MAX_MBAP_LENGTH = 254  # unit id + the largest Modbus PDU (253 bytes)
PARTIAL_FRAME_TIMEOUT = 2.0  # an unfinished frame older than this closes the connection [s]


class GatewaySettings(BaseSettings):
    """Settings of the gateway process (environment prefix ``SPADER_GATEWAY_``)."""

    model_config = SettingsConfigDict(env_prefix="SPADER_GATEWAY_")

    host: str = "127.0.0.1"
    port: Port = 5020
    max_connections: int = 32
    event_loop: EventLoop = "uvloop"
    service_peers: list[str] = ["127.0.0.2"]
    plc_peers: list[str] = ["127.0.0.3"]
    # Modbus/TCP Security: a second listener with TLS and required client certificates.
    tls_port: Port | None = None
    tls_cert: Path | None = None  # the gateway's certificate chain (PEM)
    tls_key: Path | None = None  # its private key (PEM)
    tls_client_ca: Path | None = None  # the CA that signs the clients' certificates (PEM)

    @model_validator(mode="after")
    def _tls_complete(self) -> GatewaySettings:
        missing = [n for n in ("tls_cert", "tls_key", "tls_client_ca") if getattr(self, n) is None]
        if self.tls_port is not None and missing:
            raise ValueError(f"tls_port: Modbus/TCP Security needs {', '.join(missing)} as well")
        return self


def identity() -> ModbusDeviceIdentification:
    """Device identification (function 43/14) naming the emulated controller."""
    return ModbusDeviceIdentification(
        info_name={
            "VendorName": "Advantech (emulated by SPADER Cell)",
            "ProductCode": "APAX-5580",
            "VendorUrl": "",
            "ProductName": "APAX controller tag memory",
            "ModelName": "SPADER Cell gateway",
            "MajorMinorRevision": "0.1",
        }
    )


@dataclass
class TagMemory:
    """The access rules and the feedback mirror, as the SimDevice action."""

    service_peers: frozenset[str]
    plc_peers: frozenset[str]
    mirror: list[int] = field(default_factory=lambda: [0] * tags.FEEDBACK_COUNT)
    refused: int = 0

    def writer_of(self, address: int, count: int) -> frozenset[str] | None:
        """Peers allowed to write holding registers [address, address + count), None if no block owns them all."""
        end = address + count
        for base, size, peers in ((tags.SETPOINT_HR, tags.SETPOINT_COUNT, self.service_peers),
                                  (tags.FEEDBACK_HR, tags.FEEDBACK_COUNT, self.plc_peers),
                                  (tags.JOB_HR, tags.JOB_COUNT, self.plc_peers),
                                  (tags.JOB_STATUS_HR, tags.JOB_STATUS_COUNT, self.service_peers),
                                  (tags.PARTS_HR, tags.PARTS_COUNT, self.plc_peers)):
            if address >= base and end <= base + size:
                return peers
        return None

    async def action(
        self, func_code: int, start_address: int, address: int, count: int, registers: list[int],
        set_values: list[int] | list[bool] | None,
    ) -> ExcCodes | None:
        """Called by pymodbus on every access: refuse foreign writes, keep the mirror."""
        if func_code in _WRITE_CODES:
            peer = _PEER.get()
            allowed = self.writer_of(address, count)
            if allowed is None or peer not in allowed:
                self.refused += 1
                log.warning("refused write fc=%d address=%d count=%d from %s", func_code, address, count, peer)
                return ExcCodes.ILLEGAL_ADDRESS
            if set_values is not None and tags.FEEDBACK_HR <= address < tags.FEEDBACK_HR + tags.FEEDBACK_COUNT:
                off = address - tags.FEEDBACK_HR
                self.mirror[off : off + count] = [int(v) for v in set_values]
        elif func_code == 4:
            off = tags.FEEDBACK_IR - start_address
            registers[off : off + tags.FEEDBACK_COUNT] = self.mirror
        return None


def build_device(memory: TagMemory) -> SimDevice:
    """The controller as a pymodbus SimDevice: the five holding blocks of the tag map, the mirrored input block."""
    reg = DataType.REGISTERS
    return SimDevice(
        id=tags.DEVICE_ID,
        simdata=(
            [SimData(0, count=16, values=False, datatype=DataType.BITS)],
            [SimData(0, count=16, values=False, datatype=DataType.BITS)],
            [SimData(tags.SETPOINT_HR, count=tags.SETPOINT_COUNT, values=0, datatype=reg),
             SimData(tags.FEEDBACK_HR, count=tags.FEEDBACK_COUNT, values=0, datatype=reg),
             SimData(tags.JOB_HR, count=tags.JOB_COUNT, values=0, datatype=reg),
             SimData(tags.JOB_STATUS_HR, count=tags.JOB_STATUS_COUNT, values=0, datatype=reg),
             SimData(tags.PARTS_HR, count=tags.PARTS_COUNT, values=0, datatype=reg)],
            [SimData(tags.FEEDBACK_IR, count=tags.FEEDBACK_COUNT, values=0, datatype=reg, readonly=True)],
        ),
        identity=identity(),
        action=memory.action,
    )


class _PeerAwareHandler(ServerRequestHandler):
    """Request handler that guards the connection and makes the peer's address visible to the tag memory.

    A frame whose MBAP header is not Modbus/TCP (protocol id 0, length 2..254) closes the
    connection (pymodbus alone would drop the bytes and leave the connection wedged); a
    partial frame left unfinished for ``PARTIAL_FRAME_TIMEOUT`` closes it too; connections
    beyond the server's limit are closed at once.
    """

    _partial_timer: asyncio.TimerHandle | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        """Count the connection; close it at once when the server is full."""
        super().connection_made(transport)
        server = self.server
        server.open_connections += 1
        self._counted = True
        if server.open_connections > server.max_connections:
            log.warning("connection refused: %d open, limit %d", server.open_connections - 1, server.max_connections)
            transport.close()

    def connection_lost(self, exc: Exception | None) -> None:
        """Release the connection's place."""
        if getattr(self, "_counted", False):
            self.server.open_connections -= 1
            self._counted = False
        if self._partial_timer is not None:
            self._partial_timer.cancel()
        super().connection_lost(exc)

    def _drop(self, why: str) -> None:
        peer = self.transport.get_extra_info("peername") if self.transport else None
        log.warning("closing connection from %s: %s", peer, why)
        self.server.dropped += 1
        if self.transport:
            self.transport.close()

    def callback_data(self, data: bytes, addr: tuple | None = None) -> int:
        """Check every MBAP header in the buffer before pymodbus decodes it."""
        offset = 0
        while len(data) - offset >= 6:
            _tid, protocol, length = struct.unpack_from(">HHH", data, offset)
            if protocol != 0 or not 2 <= length <= MAX_MBAP_LENGTH:
                self._drop(f"not a Modbus/TCP frame (protocol id {protocol}, length {length})")
                return len(data)
            if len(data) - offset < 6 + length:
                break
            offset += 6 + length
        if self._partial_timer is not None:
            self._partial_timer.cancel()
            self._partial_timer = None
        used = super().callback_data(data, addr)
        if used < len(data):
            self._partial_timer = asyncio.get_running_loop().call_later(
                PARTIAL_FRAME_TIMEOUT, self._drop, "frame left unfinished"
            )
        return used

    async def handle_request(self, *args: Any, **kwargs: Any) -> None:
        """Handle a request with its peer known to the datastore.

        Whatever pymodbus passes goes on: 3.16.3 passes the PDU, the releases before it none.
        """
        peer = self.transport.get_extra_info("peername") if self.transport else None
        token = _PEER.set(str(peer[0]) if peer else "")
        try:
            await super().handle_request(*args, **kwargs)
        finally:
            _PEER.reset(token)


class _Guarded:
    """What both listeners add to pymodbus: a connection limit and guarded, peer-aware handlers."""

    def __init__(self, *args: object, max_connections: int = 32, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[call-arg]
        self.max_connections = max_connections
        self.open_connections = 0
        self.dropped = 0

    def callback_new_connection(self) -> ServerRequestHandler:
        """One guarded, peer-aware handler per connection."""
        hooks = (getattr(self, name) for name in ("trace_packet", "trace_pdu", "trace_connect"))  # the base's hooks
        return _PeerAwareHandler(self, *hooks)  # type: ignore[arg-type]


class GatewayServer(_Guarded, ModbusTcpServer):
    """pymodbus TCP server whose connections carry their peer address and are guarded."""


class GatewayTlsServer(_Guarded, ModbusTlsServer):
    """The same over TLS (pymodbus's TLS framer: MBAP inside TLS, as Modbus/TCP Security has it)."""


def server_tls_context(cert: Path, key: Path, client_ca: Path) -> ssl.SSLContext:
    """TLS 1.2+ server context that requires a client certificate signed by ``client_ca``."""
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    ctx.minimum_version = ssl.TLSVersion.TLSv1_2
    ctx.load_cert_chain(cert, key)
    ctx.load_verify_locations(client_ca)
    ctx.verify_mode = ssl.CERT_REQUIRED
    return ctx


@dataclass
class Gateway:
    """A configured gateway: settings, tag memory and device (the server starts in ``run_gateway``)."""

    settings: GatewaySettings
    memory: TagMemory
    device: SimDevice
    server: GatewayServer | None = None
    tls_server: GatewayTlsServer | None = None


def build_gateway(settings: GatewaySettings) -> Gateway:
    """Everything of the gateway that needs no event loop."""
    memory = TagMemory(frozenset(settings.service_peers), frozenset(settings.plc_peers))
    return Gateway(settings, memory, build_device(memory))


async def run_gateway(gw: Gateway, ready: asyncio.Event | None = None) -> None:
    """Serve until cancelled; whatever fails on the way up, every listener that started is closed again."""
    s = gw.settings
    # The TLS context first: a bad certificate or key fails here, before anything listens.
    sslctx = (server_tls_context(s.tls_cert, s.tls_key, s.tls_client_ca)
              if s.tls_port is not None and s.tls_cert and s.tls_key and s.tls_client_ca else None)
    try:
        gw.server = GatewayServer(gw.device, identity=identity(), address=(s.host, s.port),
                                  max_connections=s.max_connections)
        await gw.server.serve_forever(background=True)
        log.info("gateway listening on %s:%d (device id %d)", s.host, s.port, tags.DEVICE_ID)
        if sslctx is not None:
            gw.tls_server = GatewayTlsServer(gw.device, identity=identity(), address=(s.host, s.tls_port),
                                             sslctx=sslctx, max_connections=s.max_connections)
            await gw.tls_server.serve_forever(background=True)
            log.info("gateway listening for Modbus/TCP Security on %s:%d (client certificates required)",
                     s.host, s.tls_port)
        if ready is not None:
            ready.set()
        await asyncio.Event().wait()
    finally:
        for server in (gw.server, gw.tls_server):
            if server is not None:
                await server.shutdown()


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``spader gateway``."""
    p = argparse.ArgumentParser(prog="spader gateway", description=__doc__)
    p.add_argument("--host")
    p.add_argument("--port", type=int)
    p.add_argument("--tls-port", type=int, help="also listen for Modbus/TCP Security here (802 by convention)")
    a = p.parse_args(argv)
    overrides = {k: v for k, v in (("host", a.host), ("port", a.port), ("tls_port", a.tls_port)) if v is not None}
    gw = build_gateway(GatewaySettings(**overrides))
    with contextlib.suppress(KeyboardInterrupt), asyncio.Runner(loop_factory=loop_factory(gw.settings.event_loop)) \
            as runner:
        runner.run(run_gateway(gw))
    return 0
