"""A minimal viser websocket client, for tests and the benchmark: no browser, the real protocol.

It speaks viser 1.1.1's wire format (`viser/infra/_infra.py`): the server sends frames of
[decompressed size, compressed size (8 bytes each, little-endian), zstd-compressed msgpack
{"messages": [...]}, raw binary buffers]; the client sends plain msgpack dicts with a "type".
It keeps the GUI elements it is sent (by uuid, with their label, value and markdown), answers
localStorage requests from an in-memory dict (the "browser's" storage), and can set inputs and
press buttons by label, as a person would.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import msgspec.msgpack
import websockets
import zstandard


@dataclass
class Element:
    """One GUI element as the client holds it."""

    uuid: str
    type: str
    label: str | None
    value: Any = None
    markdown: str = ""
    props: dict = field(default_factory=dict)


class ProbeClient:
    """One websocket connection to a viser server (asyncio); `storage` plays the browser's localStorage."""

    def __init__(self, url: str, storage: dict[str, str] | None = None, size: tuple[int, int] = (1280, 800)):
        self.url = url.replace("http://", "ws://")
        self.storage = storage if storage is not None else {}
        self.size = size
        self.elements: dict[str, Element] = {}
        self.frames = 0  # websocket frames received: each is one of the server's message windows
        self.replayed = False  # the shared scene's backlog (points, boxes) has all arrived
        self._ws: websockets.ClientConnection | None = None
        self._reader: asyncio.Task | None = None
        self._changed = asyncio.Event()
        self._watchers: list[Callable[[dict], None]] = []
        self._decompress = zstandard.ZstdDecompressor()

    async def connect(self) -> None:
        import viser

        protocol = websockets.Subprotocol(f"viser-v{viser.__version__}")  # viser refuses other versions
        self._ws = await websockets.connect(self.url, subprotocols=[protocol], max_size=2**26)
        self._reader = asyncio.create_task(self._read())
        width, height = self.size
        # The server counts a client as connected at its first camera message.
        await self.send(
            type="ViewerCameraMessage", wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.0, 0.0, 5.0), fov=1.0,
            near=0.01, far=1000.0, image_height=height, image_width=width, look_at=(0.0, 0.0, 0.0),
            up_direction=(0.0, 0.0, 1.0),
        )  # fmt: skip

    async def close(self) -> None:
        if self._ws is not None:
            await self._ws.close()
        if self._reader is not None:
            self._reader.cancel()

    async def send(self, **message: Any) -> None:
        assert self._ws is not None, "connect first"
        await self._ws.send(msgspec.msgpack.encode(message))

    # --- acting like a person ------------------------------------------------------------------

    def element(self, label: str, visible_only: bool = True) -> Element:
        found = [e for e in self.elements.values() if e.label == label]
        if visible_only:
            found = [e for e in found if e.props.get("visible", True)] or found
        if not found:
            raise KeyError(f"no GUI element labelled {label!r}")
        return found[-1]

    async def set_value(self, label: str, value: Any) -> None:
        element = self.element(label)
        element.value = value
        await self.send(type="GuiUpdateMessage", uuid=element.uuid, updates={"value": value})

    async def click(self, label: str) -> None:
        await self.send(type="GuiUpdateMessage", uuid=self.element(label).uuid, updates={"value": True})

    def markdown(self) -> list[str]:
        return [e.markdown for e in self.elements.values() if e.type == "GuiMarkdownMessage"]

    def has_text(self, needle: str) -> bool:
        return any(needle in md for md in self.markdown())

    async def wait_for(self, predicate: Callable[[], bool], timeout: float = 5.0) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("the page did not reach the expected state")
            self._changed.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._changed.wait(), timeout=min(left, 0.5))

    def watch(self, fn: Callable[[dict], None]) -> Callable[[], None]:
        """Call `fn` with each message as it arrives (on the reader task); returns an unwatch function."""
        self._watchers.append(fn)
        return lambda: self._watchers.remove(fn)

    # --- reading the server's messages ---------------------------------------------------------

    async def _read(self) -> None:
        assert self._ws is not None
        try:
            async for raw in self._ws:
                if isinstance(raw, bytes):
                    self.frames += 1
                    for message in self._decode(raw):
                        await self._handle(message)
                    self._changed.set()
        except websockets.ConnectionClosed:
            pass

    def _decode(self, raw: bytes) -> list[dict]:
        size = int.from_bytes(raw[:8], "little")
        compressed = int.from_bytes(raw[8:16], "little")
        inner = self._decompress.decompress(raw[16 : 16 + compressed], max_output_size=size)
        return list(msgspec.msgpack.decode(inner)["messages"])

    async def _handle(self, m: dict) -> None:
        kind = m.get("type", "")
        for fn in list(self._watchers):
            fn(m)
        if kind == "GuiUpdateMessage" and m["uuid"] in self.elements:
            e = self.elements[m["uuid"]]
            for key, value in m["updates"].items():
                if key == "value":
                    e.value = value
                elif key == "_markdown":
                    e.markdown = value
                else:
                    e.props[key] = value
        elif kind == "ReplayDoneMessage":
            self.replayed = True
        elif kind == "GuiRemoveMessage":
            self.elements.pop(m["uuid"], None)
        elif kind.startswith("Gui") and "uuid" in m and isinstance(m.get("props"), dict):
            props = m["props"]
            self.elements[m["uuid"]] = Element(
                uuid=m["uuid"], type=kind, label=props.get("label"), value=m.get("value"),
                markdown=props.get("_markdown", ""), props=dict(props),
            )  # fmt: skip
        elif kind == "LocalStorageGetItemRequestMessage":
            await self.send(type="LocalStorageGetItemResponseMessage", value=self.storage.get(m["key"]),
                            error=None, request_uuid=m["request_uuid"])  # fmt: skip
        elif kind == "LocalStorageSetItemMessage":
            self.storage[m["key"]] = m["value"]
        elif kind == "LocalStorageRemoveItemMessage":
            self.storage.pop(m["key"], None)


class BackgroundLoop:
    """An asyncio loop on a daemon thread, so synchronous tests can keep probe clients connected."""

    def __init__(self) -> None:
        import threading

        self.loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self.loop.run_forever, name="probe-loop", daemon=True)
        self._thread.start()

    def run(self, coro, timeout: float = 30.0):
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(timeout)

    def stop(self) -> None:
        self.loop.call_soon_threadsafe(self.loop.stop)
        self._thread.join(timeout=5)
