#!/usr/bin/python3
"""A TCP proxy that adds latency, for fault tests (scripts/fault-test.sh).

Debian's kernel here has no `tc netem`, so latency is added in user space:
every chunk read from one side is written to the other DELAY ms after it
arrived, in order, in both directions. The delay is read from a control
file (a number of milliseconds) every 200 ms, so a test can change it while
connections are open. Connecting upstream gives up after --connect-timeout-s
and closes the client's connection, as an unreachable server would look.

  delay_proxy.py --listen 127.0.0.1:7000 --to 10.0.0.1:50051 --control FILE
"""
import argparse
import asyncio
import os
import time

delay_s = 0.0


async def watch_control(path):
    global delay_s
    while True:
        try:
            with open(path) as f:
                delay_s = max(0.0, float(f.read().strip() or 0) / 1000.0)
        except (OSError, ValueError):
            pass
        await asyncio.sleep(0.2)


async def pump(reader, writer):
    """Copies reader to writer, each chunk held until its due time."""
    queue = asyncio.Queue()

    async def read_side():
        while True:
            data = await reader.read(1 << 16)
            await queue.put((time.monotonic() + delay_s, data))
            if not data:
                return

    async def write_side():
        while True:
            due, data = await queue.get()
            wait = due - time.monotonic()
            if wait > 0:
                await asyncio.sleep(wait)
            if not data:
                if writer.can_write_eof():
                    writer.write_eof()
                return
            writer.write(data)
            await writer.drain()

    reading = asyncio.ensure_future(read_side())
    try:
        await write_side()
    finally:
        reading.cancel()


async def handle(client_reader, client_writer, host, port, connect_timeout):
    try:
        up_reader, up_writer = await asyncio.wait_for(asyncio.open_connection(host, port), connect_timeout)
    except (OSError, asyncio.TimeoutError):
        client_writer.close()
        return
    try:
        await asyncio.gather(pump(client_reader, up_writer), pump(up_reader, client_writer))
    except (OSError, asyncio.CancelledError):
        pass
    finally:
        for w in (client_writer, up_writer):
            w.close()


async def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--listen", required=True, help="HOST:PORT to accept on")
    ap.add_argument("--to", required=True, help="HOST:PORT to forward to")
    ap.add_argument("--control", required=True, help="file holding the delay in ms")
    ap.add_argument("--connect-timeout-s", type=float, default=5.0)
    args = ap.parse_args()
    lhost, lport = args.listen.rsplit(":", 1)
    thost, tport = args.to.rsplit(":", 1)
    if not os.path.exists(args.control):
        with open(args.control, "w") as f:
            f.write("0\n")
    asyncio.ensure_future(watch_control(args.control))
    server = await asyncio.start_server(
        lambda r, w: handle(r, w, thost, int(tport), args.connect_timeout_s), lhost, int(lport))
    print(f"delay_proxy: {args.listen} -> {args.to}", flush=True)
    async with server:
        await server.serve_forever()


if __name__ == "__main__":
    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        pass
