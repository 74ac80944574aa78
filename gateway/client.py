"""The Modbus/TCP client every process of the cell uses towards the gateway."""

from __future__ import annotations

from pymodbus.client import AsyncModbusTcpClient

TIMEOUT = 0.5  # a request not answered in this is a lost link [s]
RECONNECT_DELAY = (0.1, 2.0)  # backoff from the first to the largest reconnect delay [s]


def tag_client(host: str, port: int, source_address: str | None = None) -> AsyncModbusTcpClient:
    """A client bound to ``source_address`` (its identity for the write allowlists), reconnecting with backoff.

    No retries: a control loop must see a lost request at once rather than block; and one
    request at a time on the connection (pymodbus 3.16 drops pipelined requests).
    """
    return AsyncModbusTcpClient(
        host, port=port, source_address=(source_address, 0) if source_address else None, timeout=TIMEOUT,
        retries=0, reconnect_delay=RECONNECT_DELAY[0], reconnect_delay_max=RECONNECT_DELAY[1],
    )
