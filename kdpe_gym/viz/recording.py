"""Where a recording goes: a ``.rrd`` file (always), a spawned viewer, or a browser viewer.

Headless machines (CI, clusters) write the file and open it later with ``rerun view.rrd``;
``spawn`` also streams to a native viewer started on this machine (it needs a display);
``serve`` hosts rerun's gRPC server and its web viewer, for a browser on another machine.
The file is written under a temporary name and renamed when the recording is closed, so an
interrupted run never leaves a half-written ``view.rrd`` under the final name.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rerun as rr

from kdpe_gym.errors import InputError


@dataclass
class Recording:
    """An open recording stream and its output file; :meth:`close` finishes both."""

    stream: rr.RecordingStream
    path: Path
    tmp_path: Path
    server_uri: str | None = None

    def close(self) -> Path:
        """Flush everything, close the file and move it to its final name."""
        self.stream.flush()
        self.stream.disconnect()
        os.replace(self.tmp_path, self.path)
        return self.path


def open_recording(
    application_id: str,
    out: str | Path,
    *,
    spawn: bool = False,
    serve: bool = False,
    web_port: int | None = None,
    grpc_port: int = 9876,
    blueprint: Any = None,
    recording_id: str | None = None,
) -> Recording:
    """A recording stream writing to ``out`` (``.rrd``), optionally also to a viewer.

    ``recording_id`` fixes rerun's recording id (e.g. derived from the seeds), so two
    recordings of one rollout merge in the viewer instead of showing as two.
    """
    path = Path(out)
    if path.suffix != ".rrd":
        raise InputError(f"--out must be a .rrd file (rerun's format), got {path}")
    if spawn and serve:
        raise InputError("choose one of --spawn (native viewer) and --serve (browser viewer)")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    stream = rr.RecordingStream(application_id, recording_id=recording_id)
    sinks: list[Any] = [rr.FileSink(tmp)]
    uri = None
    if spawn:
        stream.spawn(port=grpc_port, connect=False)
        sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{grpc_port}/proxy"))
    if serve:
        server = rr.GrpcServerSink(port=grpc_port)
        sinks.append(server)
        uri = server.uri
    stream.set_sinks(*sinks, default_blueprint=blueprint)
    if serve:
        rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=uri)
    return Recording(stream=stream, path=path, tmp_path=tmp, server_uri=uri)
