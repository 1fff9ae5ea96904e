"""Where a campaign runs: checking ``workers``, ``client`` and a scheduler's
address before anything is written, and connecting.

A scheduler address is ``tcp://HOST:PORT`` (or ``HOST:PORT``) with a port from
1 to 65535; other transports (``tls://``, ``ucx://``, ``inproc://``) are
refused.  Before Dask is asked to connect, the address is probed: nothing
listening fails at once, and so does a server that does not greet like a Dask
scheduler (its first 8 bytes are the length of its handshake), so Dask never
reads another protocol's bytes as a frame length.  Every failure is a one-line
:class:`~quadlab.campaign.folder.CampaignError` naming the address.
"""

from __future__ import annotations

import os
import re
import socket
import struct

from quadlab.campaign.folder import CampaignError

__all__ = ["MAX_WORKERS", "check_where", "connect", "local_cluster", "probe_scheduler"]

#: Most LocalCluster worker processes.
MAX_WORKERS = 1024
#: Seconds to wait for a scheduler to accept and to greet.
PROBE_SECONDS = 5.0
#: Largest first message of a Dask scheduler (its handshake is a few hundred bytes).
MAX_HANDSHAKE_BYTES = 1 << 20
_ADDRESS = re.compile(r"(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://)?(?P<host>\[[^\]]*\]|[^:/\s]+):(?P<port>\d{1,6})/?\Z")


def check_where(workers, scheduler, client) -> None:
    """Refuse, before anything runs, a ``workers`` that is not a whole number
    from 1 to :data:`MAX_WORKERS`, a ``client`` that is not a
    ``distributed.Client``, or a malformed ``scheduler``."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or not 1 <= workers <= MAX_WORKERS):
        raise CampaignError.worded("{workers} must be between 1 and {top} (a whole number), got {got}",
                                   top=MAX_WORKERS, got=repr(workers))
    if client is not None:
        from distributed import Client

        if not isinstance(client, Client):
            raise CampaignError(f"client must be a distributed.Client, got {type(client).__name__}")
    if scheduler is not None:
        _parse(scheduler)


def _parse(address) -> tuple[str, int]:
    if not isinstance(address, str):
        raise CampaignError.worded("{scheduler} must be an address such as tcp://HOST:8786, got {got}",
                                   got=type(address).__name__)
    m = _ADDRESS.match(address.strip())
    if m is None:
        raise CampaignError.worded("{scheduler} {address!r}: expected an address such as tcp://HOST:8786",
                                   address=address)
    scheme = (m["scheme"] or "tcp").lower()
    if scheme != "tcp":
        raise CampaignError.worded("{scheduler} {address!r}: only tcp:// schedulers are supported, not {scheme}://",
                                   address=address, scheme=scheme)
    port = int(m["port"])
    if not 1 <= port <= 65535:
        raise CampaignError.worded("{scheduler} {address!r}: port {port} is not a port (1 to 65535)",
                                   address=address, port=port)
    return m["host"].strip("[]"), port


def probe_scheduler(address: str, timeout: float = PROBE_SECONDS) -> None:
    """Connect to ``address`` and read the first 8 bytes a Dask scheduler sends
    (the length of its handshake); refuse anything else, at once."""
    host, port = _parse(address)

    def refuse(why: str) -> CampaignError:
        return CampaignError.worded("{scheduler} {address!r}: {why}", address=address, why=why)

    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except TimeoutError:
        raise refuse(f"no answer within {timeout:g} s") from None
    except OSError as exc:
        raise refuse(f"cannot connect: {exc.strerror or exc}") from None
    with sock:
        try:
            head = b""
            while len(head) < 8:
                chunk = sock.recv(8 - len(head))
                if not chunk:
                    raise refuse("the server closed the connection: not a Dask scheduler")
                head += chunk
        except TimeoutError:
            raise refuse(f"the server there did not greet like a Dask scheduler within {timeout:g} s") from None
        except OSError as exc:
            raise refuse(f"cannot read from it: {exc.strerror or exc}") from None
    (length,) = struct.unpack("<Q", head)
    if not 0 < length <= MAX_HANDSHAKE_BYTES:
        raise refuse("the server there does not speak Dask's protocol")


def connect(workers, scheduler, client):
    """``(client, cluster or None, owned)``: the given client, the scheduler at
    ``scheduler`` (probed first) or a new LocalCluster of ``workers``."""
    from distributed import Client

    if client is not None:
        return client, None, False
    if scheduler is not None:
        probe_scheduler(scheduler)
        try:
            return Client(scheduler, timeout="10s"), None, True
        except Exception as exc:  # whatever Dask raises, the address is the user's
            text = str(exc).strip().splitlines()
            raise CampaignError.worded("{scheduler} {address!r}: cannot connect: {why}", address=scheduler,
                                       why=f"{type(exc).__name__}: {text[0] if text else ''}"[:300]) from None
    cluster = local_cluster(workers)
    return Client(cluster), cluster, True


def local_cluster(workers: int | None = None):
    """A ``distributed.LocalCluster`` of ``workers`` single-threaded processes
    (default: the number of cores), every server on 127.0.0.1, no dashboard
    (the scheduler's bare HTTP endpoint on a free port, not 8787)."""
    from distributed import LocalCluster

    check_where(workers, None, None)
    return LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                        host="127.0.0.1", dashboard_address=None, silence_logs=40,
                        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
