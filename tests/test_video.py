"""The videos the project writes for people are H.264 that a browser plays (not OpenCV's mp4v)."""

import numpy as np
import pandas as pd
import pytest

from ehil.rollout.trial import write_trial_video
from ehil.vocabulary.video import VideoWriter, read_video, write_video

PAGE = """<html><body><div id="out">pending</div>
<video id="v" src="{src}" muted autoplay playsinline></video>
<script>
const v = document.getElementById('v'), o = document.getElementById('out');
v.addEventListener('error', () => {{ o.textContent = 'error ' + (v.error && v.error.code); }});
v.addEventListener('timeupdate', () => {{
  if (v.currentTime < 0.2) return;
  const c = document.createElement('canvas'); c.width = v.videoWidth; c.height = v.videoHeight;
  const g = c.getContext('2d'); g.drawImage(v, 0, 0);
  const p = g.getImageData({x}, {y}, 1, 1).data;
  o.textContent = 'played ' + v.videoWidth + 'x' + v.videoHeight + ' rgb ' + p[0] + ' ' + p[1] + ' ' + p[2];
}});
</script></body></html>"""


def _played(render_page, tmp_path, video, x, y):
    page = tmp_path / f"{video.stem}.html"
    page.write_text(PAGE.format(src=video.name, x=x, y=y))
    dom = render_page(page)
    return dom[dom.index('<div id="out">') + 14:dom.index("</div>")]


def test_round_trip_is_deterministic_and_pads_odd_sides(tmp_path):
    frames = [np.full((49, 65, 3), (10 * i, 100, 200 - 5 * i), np.uint8) for i in range(20)]
    a = write_video(tmp_path / "a.mp4", frames, 25)
    b = write_video(tmp_path / "b.mp4", frames, 25)
    assert a.read_bytes() == b.read_bytes()  # DVC sees the same output on a rerun
    back = read_video(a)
    assert back.shape == (20, 50, 66, 3)  # yuv420p: even sides, one replicated pixel
    assert np.abs(back[:, :49, :65].astype(int) - np.stack(frames)).mean() < 3
    import cv2

    cap = cv2.VideoCapture(str(a))  # ingest and the tests still read it with OpenCV
    assert cap.get(cv2.CAP_PROP_FRAME_COUNT) == 20 and cap.get(cv2.CAP_PROP_FPS) == 25
    cap.release()


def test_bad_frames_are_refused_and_leave_no_file(tmp_path):
    path = tmp_path / "bad.mp4"
    with pytest.raises(ValueError, match="frame 1 is 32x16"):
        with VideoWriter(path, 25) as w:
            w.write(np.zeros((24, 32, 3), np.uint8))
            w.write(np.zeros((16, 32, 3), np.uint8))
    assert not path.exists()
    with pytest.raises(ValueError, match="RGB uint8"):
        with VideoWriter(path, 25) as w:
            w.write(np.zeros((24, 32), np.float32))
    assert not path.exists()


def test_a_trial_video_plays_in_chromium(tmp_path, render_page):
    """A closed-loop trial's video (as evaluate_online logs it to MLflow) decodes and plays in
    Debian's headless Chromium, colours right; OpenCV's mp4v, which it replaced, does not play."""
    n, h, w = 30, 48, 64
    bgr = np.zeros((n, h, w, 3), np.uint8)
    bgr[..., 0] = 255  # blue, as the world renders (BGR)
    trace = pd.DataFrame({"t": np.arange(n) / 25, "phase": 1, "state": 2, "omega": 0.1, "theta": 0.5,
                          "true_target_ml": 10.0, "rules": "hold"})
    video = write_trial_video(list(bgr), trace, {"method": "ehil", "capacity_ml": 100.0}, tmp_path / "trial.mp4")
    said = _played(render_page, tmp_path, video, x=20, y=20)
    assert said.startswith(f"played {2 * w}x{2 * h + 46}"), said
    r, g, b = map(int, said.split("rgb ")[1].split())
    assert b > 200 and r < 50 and g < 50, said  # the camera's blue is blue in the browser

    import cv2

    old = tmp_path / "mp4v.mp4"
    writer = cv2.VideoWriter(str(old), cv2.VideoWriter_fourcc(*"mp4v"), 25, (w, h))
    for f in bgr:
        writer.write(f)
    writer.release()
    assert _played(render_page, tmp_path, old, x=5, y=5).startswith("error"), "mp4v played: the test cannot tell"
