"""Where a recording goes: a ``.rrd`` file, a spawned native viewer, or a browser viewer.

Headless machines (CI, clusters) write the file and open it later with ``rerun view.rrd``;
``spawn`` streams to rerun's native viewer started on this machine (it needs a display and the
``rerun`` executable that rerun-sdk installs); ``serve`` hosts rerun's gRPC server and its web
viewer, for a browser on another machine. With a viewer the file is optional (``out=None``):
the viewer holds the data. The file is written under a temporary name and renamed when the
recording is closed, so an interrupted run never leaves a half-written ``view.rrd`` under the
final name (:meth:`Recording.discard`, or leaving a ``with`` block by an exception, removes it).
"""

from __future__ import annotations

import os
import shutil
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rerun as rr

from kdpe_gym.errors import InputError

VIEWER_EXECUTABLE = "rerun"


@dataclass
class Recording:
    """An open recording stream and where it goes; :meth:`close` finishes it.

    Attributes:
        stream: the stream to log to.
        path: the ``.rrd`` file written on :meth:`close`, or ``None`` (viewer only).
        tmp_path: where the file is written until then.
        server_uri: with ``serve``: the gRPC server's URI as rerun gives it
            (``rerun+http://…/proxy``, ``…/relay`` since rerun 0.47).
        viewer_url: with ``spawn``: the URI the spawned viewer listens on.
    """

    stream: rr.RecordingStream
    path: Path | None
    tmp_path: Path | None
    server_uri: str | None = None
    viewer_url: str | None = None

    def close(self) -> Path | None:
        """Flush everything to every sink, close them and move the file to its final name;
        returns the file (``None`` without one)."""
        self.stream.flush()
        self.stream.disconnect()
        if self.tmp_path is not None and self.path is not None:
            os.replace(self.tmp_path, self.path)
        return self.path

    def discard(self) -> None:
        """Close the sinks and delete the partial file (after an error)."""
        self.stream.disconnect()
        if self.tmp_path is not None:
            self.tmp_path.unlink(missing_ok=True)

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, kind, error, traceback) -> None:
        if kind is not None:
            self.discard()


def has_display() -> bool:
    """Whether a native window can open: on Linux and the BSDs an X11 or Wayland display must
    be named (``DISPLAY`` / ``WAYLAND_DISPLAY``); macOS and Windows always have a desktop."""
    if sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def viewer_executable() -> str | None:
    """rerun's native viewer: ``rerun`` on ``PATH``, else the one installed beside this
    Python (a virtual environment's ``bin/`` is not on ``PATH`` unless it is activated)."""
    search = os.pathsep.join([os.environ.get("PATH", ""), str(Path(sys.executable).parent)])
    return shutil.which(VIEWER_EXECUTABLE, path=search)


def _listening(port: int, wait: float) -> bool:
    """Whether something accepts TCP connections on ``127.0.0.1:port`` within ``wait`` s."""
    deadline = time.monotonic() + wait
    while True:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return True
        except OSError:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.1)


def spawn_viewer(stream: rr.RecordingStream, port: int) -> str:
    """Start rerun's native viewer listening on ``port`` (rerun reuses one already listening
    there) and return the URI to stream to. Raises :class:`InputError` in one line when it
    cannot: no display, no viewer executable, or a viewer that exits instead of listening
    (rerun itself only warns then, and the recording would go nowhere)."""
    if not has_display():
        raise InputError(
            "--spawn needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set): write the "
            "recording with --out FILE.rrd and open it with `rerun FILE.rrd` where there is "
            "one, or use --serve to watch it in a browser"
        )
    executable = viewer_executable()
    if executable is None:
        raise InputError(
            f"--spawn needs rerun's viewer, the `{VIEWER_EXECUTABLE}` executable of rerun-sdk, "
            f"on PATH or beside {sys.executable}; reinstall rerun-sdk or use --out/--serve"
        )
    try:
        rr.spawn(
            port=port,
            connect=False,
            executable_path=executable,
            hide_welcome_screen=True,
            recording=stream,  # rerun ignores spawn() without an enabled recording
        )
    except (RuntimeError, OSError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise InputError(f"--spawn could not start rerun's viewer ({executable}): {first}") from err
    if not _listening(port, wait=2.0):
        raise InputError(
            f"--spawn: rerun's viewer ({executable}) did not start listening on port {port} "
            "(its own error is printed above; a display it cannot open is the usual cause): "
            "use --out FILE.rrd or --serve instead"
        )
    return f"rerun+http://127.0.0.1:{port}/proxy"


def open_recording(
    application_id: str,
    out: str | Path | None,
    *,
    spawn: bool = False,
    serve: bool = False,
    web_port: int | None = None,
    grpc_port: int = 9876,
    blueprint: Any = None,
    recording_id: str | None = None,
) -> Recording:
    """A recording stream writing to ``out`` (``.rrd``) and/or to a viewer.

    ``spawn`` streams to a native viewer on this machine listening on ``grpc_port``; ``serve``
    hosts a gRPC server on ``grpc_port`` (all interfaces) and rerun's web viewer on
    ``web_port`` (default 9090; rerun picks a free one when 9090 is taken) connected to it.
    ``out`` may be ``None`` only with one of them.
    ``recording_id`` fixes rerun's recording id (e.g. derived from the seeds), so two
    recordings of one rollout merge in the viewer instead of showing as two.
    """
    if spawn and serve:
        raise InputError("choose one of --spawn (native viewer) and --serve (browser viewer)")
    if out is None and not (spawn or serve):
        raise InputError("nowhere to send the recording: pass --out FILE.rrd, --spawn or --serve")
    path = tmp = None
    if out is not None:
        path = Path(out)
        if path.suffix != ".rrd":
            raise InputError(f"--out must be a .rrd file (rerun's format), got {path}")
    stream = rr.RecordingStream(application_id, recording_id=recording_id)
    sinks: list[Any] = []
    viewer_url = server_uri = None
    if spawn:
        viewer_url = spawn_viewer(stream, grpc_port)
        sinks.append(rr.GrpcSink(viewer_url))
    if serve:
        server = rr.GrpcServerSink(port=grpc_port)
        sinks.append(server)
        server_uri = server.uri
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp")
        sinks.append(rr.FileSink(tmp))
    try:
        stream.set_sinks(*sinks, default_blueprint=blueprint)  # the gRPC server binds here
        if serve:
            rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=server_uri)
    except RuntimeError as err:  # rerun's "Failed to listen: Address already in use"
        stream.disconnect()
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise InputError(
            f"--serve could not listen (--grpc-port {grpc_port}, --web-port "
            f"{web_port or 9090}): {' '.join(str(err).split())}; pick other ports"
        ) from err
    return Recording(
        stream=stream, path=path, tmp_path=tmp, server_uri=server_uri, viewer_url=viewer_url
    )
