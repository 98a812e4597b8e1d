"""Where a recording goes: ``--spawn`` and ``--serve`` reach rerun's own viewer API with the
right arguments and need no ``.rrd``; without a display or viewer ``--spawn`` is one line."""

from __future__ import annotations

import re
import socket
import sys
from pathlib import Path

import pytest
import rerun as rr

import kdpe_gym.viz.commands as commands
import tests.manipulation.wrappers.toy_env  # noqa: F401  (registers the toy env)
from kdpe_gym.cli import main
from kdpe_gym.errors import InputError
from kdpe_gym.viz.recording import open_recording
from tests.viz.recording_reader import read_recording

TOY = "tests.manipulation.wrappers.toy_env:KDPEToyReach-v0"


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _rollout(checkpoint: Path, *extra: str) -> list[str]:
    return ["view", "rollout", "--checkpoint", str(checkpoint), "--task", TOY, "--seed", "1",
            "--population", "3", "--max-steps", "8", "--cameras", "", "--cloud-cameras", "",
            "--threads", "1", *extra]  # fmt: skip


def _no_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix in (".rrd", ".tmp"))


class StandInViewer:
    """Replaces ``rerun.spawn``: records its arguments and, as the real viewer would, hosts a
    gRPC server on the port it is given (a rerun ``GrpcServerSink``), so the command's client
    sink has somewhere to stream to."""

    def __init__(self) -> None:
        self.calls: list[dict] = []
        self.server: rr.RecordingStream | None = None

    def __call__(self, **kwargs) -> None:
        self.calls.append(kwargs)
        self.server = rr.RecordingStream("stand_in_viewer")
        self.server.set_sinks(rr.GrpcServerSink(bind_ip="127.0.0.1", port=kwargs["port"]))


def test_spawn_streams_to_rerun_viewer_without_a_file(
    tiny_checkpoint, tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("DISPLAY", ":0")
    viewer = StandInViewer()
    monkeypatch.setattr(rr, "spawn", viewer)
    port = _free_port()
    assert main(_rollout(tiny_checkpoint, "--spawn", "--grpc-port", str(port))) == 0
    assert "streamed to the viewer" in capsys.readouterr().out
    (call,) = viewer.calls
    assert call["port"] == port and call["connect"] is False
    assert Path(call["executable_path"]).name.startswith("rerun")  # rerun-sdk's own viewer
    assert _no_files(tmp_path) == []  # the viewer holds the data: no view.rrd by default
    # --out keeps a file as well, with the whole recording in it
    out = tmp_path / "kept.rrd"
    port = _free_port()
    assert (
        main(_rollout(tiny_checkpoint, "--spawn", "--grpc-port", str(port), "--out", str(out))) == 0
    )
    assert viewer.calls[-1]["port"] == port
    assert len(read_recording(out)["/world/population/trajectories"]) == 1
    assert _no_files(tmp_path) == [out]


def test_spawn_without_a_display_or_a_viewer_is_one_line(
    tiny_checkpoint, tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    viewer = StandInViewer()
    monkeypatch.setattr(rr, "spawn", viewer)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(_rollout(tiny_checkpoint, "--spawn")) == 2
    err = capsys.readouterr().err
    assert "needs a display" in err and "rerun FILE.rrd" in err and err.count("\n") == 1
    # a display but no viewer executable anywhere
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setattr(sys, "executable", str(tmp_path / "python"))
    assert main(_rollout(tiny_checkpoint, "--spawn")) == 2
    err = capsys.readouterr().err
    assert "needs rerun's viewer" in err and err.count("\n") == 1
    assert viewer.calls == [] and _no_files(tmp_path) == []


def test_a_viewer_that_fails_to_start_is_one_line(monkeypatch):
    def failing_spawn(**kwargs):
        raise RuntimeError("Failed to spawn Rerun Viewer:\n  no such device")

    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(rr, "spawn", failing_spawn)
    with pytest.raises(InputError, match=r"could not start rerun's viewer .*: Failed to spawn"):
        open_recording("x", None, spawn=True, grpc_port=_free_port())


def test_serve_hosts_rerun_grpc_server_and_web_viewer(
    tiny_checkpoint, tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    web_calls: list[dict] = []
    monkeypatch.setattr(rr, "serve_web_viewer", lambda **kwargs: web_calls.append(kwargs))
    server_calls: list[dict] = []
    real_server = rr.GrpcServerSink

    def server_sink(*args, **kwargs):
        server_calls.append(kwargs)
        return real_server(*args, **kwargs)

    monkeypatch.setattr(rr, "GrpcServerSink", server_sink)
    reachable: list[bool] = []

    def ctrl_c(seconds: float) -> None:
        """The serve loop's sleep: check the server answers, then stop as Ctrl-C would."""
        with socket.create_connection(("127.0.0.1", port), timeout=5):
            reachable.append(True)
        raise KeyboardInterrupt

    monkeypatch.setattr(commands.time, "sleep", ctrl_c)
    port = _free_port()
    args = _rollout(tiny_checkpoint, "--serve", "--grpc-port", str(port), "--web-port", "9123")
    assert main(args) == 0
    printed = capsys.readouterr()
    assert server_calls == [{"port": port}] and reachable == [True]
    (web,) = web_calls
    assert web["web_port"] == 9123 and web["open_browser"] is False
    route = re.fullmatch(rf"rerun\+http://[^/]+:{port}/(proxy|relay)", web["connect_to"])
    assert route, web["connect_to"]  # rerun's route: /proxy until 0.46, /relay since
    assert f"http://HOST:9123/?url=rerun+http://HOST:{port}/{route[1]}" in printed.err
    assert _no_files(tmp_path) == []
    out = tmp_path / "served.rrd"
    port = _free_port()
    assert (
        main(_rollout(tiny_checkpoint, "--serve", "--grpc-port", str(port), "--out", str(out))) == 0
    )
    assert web_calls[-1]["web_port"] is None
    assert len(read_recording(out)["/world/population/trajectories"]) == 1


def test_spawn_and_serve_exclude_each_other_and_a_sink_is_needed(tmp_path):
    with pytest.raises(SystemExit):
        main(["view", "grasp", "--spawn", "--serve"])
    with pytest.raises(InputError, match="choose one of --spawn"):
        open_recording("x", tmp_path / "a.rrd", spawn=True, serve=True)
    with pytest.raises(InputError, match="nowhere to send"):
        open_recording("x", None)


@pytest.mark.slow
def test_the_real_viewer_without_a_reachable_display_is_one_line(monkeypatch):
    """rerun-sdk's own viewer, started where its window cannot open: rerun only warns and
    returns, so the command must notice that nothing listens and say so."""
    monkeypatch.setenv("DISPLAY", ":4217")  # no X server there
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(InputError, match="did not start listening on port"):
        open_recording("x", None, spawn=True, grpc_port=_free_port())
