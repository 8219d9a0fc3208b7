"""``mike-ros animate`` from the model (GIF and MP4), its bad-input lines, and the progress bars of long
runs (tqdm on a terminal, nothing off one)."""

import os
import pty
import subprocess

from conftest import PYTHON, REPO

ENV = dict(os.environ, PYTHONPATH=REPO, MPLBACKEND="Agg")


def mike(*args, **kw):
    return subprocess.run([PYTHON, "-m", "mike_ros.cli", *args], env=ENV, capture_output=True, text=True,
                          timeout=900, **kw)


def test_animate_model_gif_with_step_down(tmp_path):
    from PIL import Image

    out = tmp_path / "walk.gif"
    p = mike("animate", "--model", "mike", "--pressure", "0.55", "--steps", "4", "--step-down", "0.001@0.3",
             "--out", str(out), "--json")
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""  # no progress bar: stderr is not a terminal
    import json

    res = json.loads(p.stdout)
    assert res["step_downs"] == [{"x_m": 0.3, "height_m": 0.001}]
    with Image.open(out) as im:
        assert im.n_frames == res["frames"] >= 20
        durations = []
        for i in range(im.n_frames):
            im.seek(i)
            durations.append(im.info["duration"])
        # played in real time: frames 1/15 s apart
        assert abs(sum(durations) / 1000.0 - res["simulated_s"]) < 0.1 * res["simulated_s"] + 0.2


def test_animate_model_mp4(tmp_path):
    out = tmp_path / "walk.mp4"
    p = mike("animate", "--model", "mike", "--steps", "2", "--out", str(out))
    assert p.returncode == 0, p.stderr
    head = out.read_bytes()[:12]
    assert head[4:8] == b"ftyp"  # an ISO media file from imageio-ffmpeg's ffmpeg


def test_animate_bad_input_is_one_line(tmp_path):
    for args, needle in ((["--out", str(tmp_path / "a.gif")], "either a BAG or --model"),
                         (["--model", "mike", "--out", str(tmp_path / "a.png")], ".gif or .mp4"),
                         ([str(tmp_path / "nope.mcap"), "--out", str(tmp_path / "a.gif")], "does not exist"),
                         (["--model", "mike", "--step-down", "x", "--out", str(tmp_path / "a.gif")], "HEIGHT@POSITION"),
                         (["--model", "mike", "--pressure", "2", "--out", str(tmp_path / "a.gif")], "pressure")):
        p = mike("animate", *args)
        assert p.returncode == 2, (args, p.stderr)
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("mike-ros animate: error:") and needle in lines[0], p.stderr


def test_animate_not_a_bag(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap file at all")
    p = mike("animate", str(bad), "--out", str(tmp_path / "a.gif"))
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert p.stderr.startswith("mike-ros animate: error:")


def _on_a_terminal(*args):
    """Run a command with stderr on a pseudo-terminal; returns (returncode, what the terminal showed)."""
    import fcntl
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a terminal has a size
    p = subprocess.Popen([PYTHON, "-m", "mike_ros.cli", *args], env=ENV, stdout=subprocess.DEVNULL,
                         stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            b = os.read(master, 4096)
        except OSError:
            break
        if not b:
            break
        chunks.append(b)
    os.close(master)
    return p.wait(timeout=900), b"".join(chunks).decode("utf-8", "replace")


def test_walk_progress_on_a_terminal_only():
    rc, shown = _on_a_terminal("walk", "--steps", "30")
    assert rc == 0
    assert "walk" in shown and "30/30" in shown and "step" in shown  # tqdm: count, rate, ETA
    rc, shown = _on_a_terminal("walk", "--steps", "30", "--quiet")
    assert rc == 0 and shown == ""
    p = mike("walk", "--steps", "5")
    assert p.returncode == 0 and p.stderr == ""
