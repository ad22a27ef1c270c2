"""The Dask executor: units as tasks on a ``distributed`` cluster, over TLS or plain TCP.

``tcp://`` is unauthenticated and unencrypted: anyone who can reach the scheduler can run code
on the workers, and the client unpickles what they send back. Use it only on a trusted
network (one machine, a private cluster network); anywhere else use ``tls://`` with
certificates (:func:`security`), which both encrypts and authenticates every endpoint.
"""

from __future__ import annotations

import re
import uuid
from typing import Callable, Mapping, Sequence

from probskin.batch.units import Unit, crash_outcome, run_unit, sentence
from probskin.errors import InputError

#: Keys of a TLS settings mapping, as :class:`distributed.Security` names them.
TLS_KEYS = ("tls_ca_file", "tls_client_cert", "tls_client_key")


def _distributed():
    try:
        import dask.distributed as distributed
    except ImportError:
        raise InputError(
            'Expected dask.distributed for `scheduler`, got no such module; install it with pip install "probskin[dask]".'
        ) from None
    return distributed


def security(tls: Mapping | None = None):
    """The :class:`distributed.Security` of a ``tls://`` scheduler: certificates from ``tls`` or the Dask config.

    Parameters
    ----------
    tls : Mapping, optional
        ``tls_ca_file`` (the CA that signed the scheduler's and workers' certificates),
        ``tls_client_cert`` and ``tls_client_key`` (this client's certificate and key, PEM;
        the key may be inside the certificate file). Without it, Dask's configuration is
        read (``distributed.comm.tls.ca-file``, ``.client.cert``, ``.client.key`` in a
        YAML file under ``~/.config/dask/`` or ``DASK_DISTRIBUTED__COMM__TLS__…``
        environment variables).

    Returns
    -------
    distributed.Security
        With ``require_encryption=True``.

    Raises
    ------
    InputError
        On an unknown key, a missing CA or client certificate, or a file that does not exist.
    """
    import os

    distributed = _distributed()
    if tls is not None:
        unknown = sorted(set(tls) - set(TLS_KEYS))
        if unknown:
            raise InputError(f"Expected TLS settings among {', '.join(TLS_KEYS)}, got {', '.join(unknown)}.")
        sec = distributed.Security(require_encryption=True, **{k: str(v) for k, v in tls.items() if v})
    else:
        sec = distributed.Security(require_encryption=True)
    for name, what in (("tls_ca_file", "CA certificate"), ("tls_client_cert", "client certificate")):
        path = getattr(sec, name, None)
        if not path:
            raise InputError(
                f"Expected a {what} for a tls:// scheduler, got none; set {name} (or "
                "distributed.comm.tls.ca-file, .client.cert and .client.key in the Dask config)."
            )
        if not os.path.isfile(path):
            raise InputError(f"Expected the {what} {path} for a tls:// scheduler, got no such file; check the path.")
    return sec


#: Seconds a scheduler has to accept the connection and answer Dask's handshake (``--connect-timeout``).
CONNECT_TIMEOUT_S = 30.0


def _handshake(distributed, address: str, timeout_s: float, connection_args: Mapping) -> None:
    """Connect to ``address`` and exchange Dask's handshake, all within ``timeout_s``, then hang up.

    ``distributed.Client``'s own ``timeout`` bounds the TCP connection but not the handshake
    that follows: a server that accepts and never answers holds it for ever. This one call is
    bounded as a whole.

    Raises
    ------
    TimeoutError
        No answer in time.
    Exception
        Whatever the connection or the reply raised (an ``OSError``, or a protocol error such
        as ``struct.error`` or ``ValueError`` for bytes that are not Dask's).
    """
    import asyncio

    async def probe():
        comm = await asyncio.wait_for(distributed.comm.connect(address, timeout=timeout_s, **connection_args),
                                      timeout_s)
        await comm.close()

    asyncio.run(probe())


def connect(scheduler, tls: Mapping | None = None, timeout_s: float = CONNECT_TIMEOUT_S):
    """A client of ``scheduler`` (an address or a connected client) and whether this call made it.

    ``tls://`` addresses use :func:`security`; ``tcp://`` ones connect in the clear. The
    connection and Dask's handshake are bounded by ``timeout_s`` (:func:`_handshake`) before
    the client is made, whose own steps are bounded alike.

    Raises
    ------
    InputError
        On a missing dask, an address that is not ``tcp://`` or ``tls://``, missing
        certificates, a ``timeout_s`` that is not a positive number, no answer from the
        scheduler within ``timeout_s`` (naming the address), or a reply that is not Dask's
        protocol (one sentence).
    """
    import math

    distributed = _distributed()
    if isinstance(scheduler, distributed.Client):
        return scheduler, False
    if not isinstance(scheduler, str) or scheduler.split("://", 1)[0] not in ("tcp", "tls") or "://" not in scheduler:
        raise InputError(f"Expected a scheduler address such as tls://HOST:8786 or tcp://HOST:8786, got {scheduler!r}.")
    if isinstance(timeout_s, bool) or not isinstance(timeout_s, (int, float)) or not (
            math.isfinite(timeout_s) and timeout_s > 0):
        raise InputError(f"Expected `connect_timeout_s` to be a positive number of seconds, got {timeout_s!r:.20}.")
    options = {"security": security(tls)} if scheduler.startswith("tls://") else {}
    connection_args = options["security"].get_connection_args("client") if options else {}
    advice = "start one with dask scheduler, or check the address and certificates"
    try:
        _handshake(distributed, scheduler, timeout_s, connection_args)
        return distributed.Client(scheduler, timeout=f"{timeout_s}s", **options), True
    except (TimeoutError, OSError) as err:  # (asyncio's TimeoutError is the built-in one)
        text = re.sub(r"^in <[^>]*>: ", "", sentence(err)).rstrip(".") if str(err).strip() else type(err).__name__
        if isinstance(err, TimeoutError) or "timed out" in text.lower():
            why = f"no answer within {timeout_s:g} s"
        else:  # refused, reset or closed: the address answered, but not as a scheduler does
            why = f"no connection ({text:.120})"
        raise InputError(f"Expected a Dask scheduler at {scheduler}, got {why}; {advice}.") from None
    except Exception as err:  # noqa: BLE001 - bytes that are not Dask's protocol: struct.error, ValueError, ...
        kind = type(err).__name__ if type(err).__module__ == "builtins" else \
            f"{type(err).__module__.split('.')[0]}.{type(err).__name__}"  # struct.error, not "error"
        reason = f"{kind}: {sentence(err).rstrip('.')}" if str(err).strip() else kind
        reason = reason if len(reason) <= 120 else reason[:119] + "…"
        raise InputError(
            f"Expected a Dask scheduler at {scheduler}, got a reply that is not Dask's protocol ({reason}); "
            "check that the address is a Dask scheduler's, and that tls:// or tcp:// matches it."
        ) from None


def run_dask(units: Sequence[Unit], client, done: Callable[[dict], None], on_stop: Callable[[], None]) -> None:
    """Run ``units`` on a Dask cluster; ``done`` gets each outcome as it arrives.

    Raises
    ------
    KeyboardInterrupt
        After ``on_stop`` (units of this run then neither start nor publish: the workers see
        the stop file in the shared output folder) and cancelling every task.
    """
    from dask.distributed import as_completed

    futures = [client.submit(run_unit, unit, pure=False, key=f"probskin-unit-{uuid.uuid4().hex}") for unit in units]
    by_key = {f.key: unit for f, unit in zip(futures, units)}
    try:
        for future in as_completed(futures):
            unit = by_key[future.key]
            try:
                outcome = future.result()
            except Exception as err:  # noqa: BLE001 - a lost worker fails its unit, not the study
                outcome = crash_outcome(unit, err)
            done(outcome)
    except KeyboardInterrupt:
        on_stop()
        raise
    finally:
        client.cancel([f for f in futures if not f.done()])
